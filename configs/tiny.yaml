# Test-sized preset: every stage runs in seconds on 2 CPU cores.
sim:
  cameras: false
  image_size: 48
demos:
  episodes: 4
  workers: 1
data:
  calib_fraction: 0.25
model:
  obs: lowdim
  d_model: 32
  n_layers: 2
  n_heads: 2
  ffn_mult: 2
  gru_hidden: 16
  cnn_widths: [8, 16]
  diffusion:
    ddim_steps: 4
stage1:
  optim:  # every stage's optimiser sits under <stage>.optim
    threads: 1  # test-sized tensors gain nothing from intra-op threads; two oversubscribe a busy CI box
    steps: 60
    batch_size: 16
    lr: 1.0e-3
    warmup_steps: 5
    ckpt_every: 30
    log_every: 10
stage2:
  num_samples: 4
  d_model: 32
  n_heads: 2
  optim:
    threads: 1
    steps: 60
    batch_size: 32
    lr: 3.0e-3
    warmup_steps: 5
    ckpt_every: 100000
    log_every: 10
stage3:
  optim:
    threads: 1
    steps: 40
    batch_size: 16
    lr: 3.0e-4
    warmup_steps: 5
    ckpt_every: 20
    log_every: 10
eval:
  trials: 2
  latency: 0.01
