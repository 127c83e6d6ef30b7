# The paper's scale (GPU): images from both cameras, a wide backbone, batch 64.
sim:
  cameras: true
  image_size: 96
demos:
  episodes: 60
  workers: 2
data:
  calib_fraction: 0.2
model:
  obs: images
  d_model: 768
  n_layers: 8
  n_heads: 12
  ffn_mult: 4
  gru_hidden: 256
  cnn_widths: [32, 64, 128, 256]
  image_token_grid: 3
  diffusion:
    ddim_steps: 10
stage1:
  optim:  # every stage's optimiser sits under <stage>.optim
    steps: 100000
    batch_size: 64
    lr: 1.0e-4
    warmup_steps: 2000
    ckpt_every: 5000
    device: cuda
