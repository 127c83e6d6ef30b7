# Trains stage 1 on one sim task within minutes on 2 CPU cores (low-dim observations; the
# 30 Hz chunk dominates the cost, see docs/method.md, "Method choices the paper leaves open").
sim:
  cameras: false
  image_size: 96
demos:
  episodes: 60
  workers: 2
data:
  calib_fraction: 0.2
model:
  obs: lowdim
  d_model: 128
  n_layers: 4
  n_heads: 4
  ffn_mult: 4
  gru_hidden: 64
  diffusion:
    ddim_steps: 10
stage1:
  optim:  # every stage's optimiser sits under <stage>.optim
    steps: 6000
    batch_size: 64
    lr: 3.0e-4
    warmup_steps: 300
    ckpt_every: 500
stage2:
  num_samples: 8
  optim:
    steps: 400
    batch_size: 64
    lr: 1.0e-3
stage3:
  optim:
    steps: 1500
    batch_size: 64
    lr: 1.0e-4
    warmup_steps: 100
    ckpt_every: 250
eval:
  trials: 20
