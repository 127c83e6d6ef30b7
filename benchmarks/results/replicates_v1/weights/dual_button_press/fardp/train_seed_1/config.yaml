sim:
  cameras: false
  image_size: 96
  lowdim: true
  episode_seconds: 10.0
  wrench_noise_std: 0.2
  wrench_bias_drift: 0.05
  wrench_latency_s: 0.01
  force_comp_lambda: 0.0001
  force_compensation: true
  end_on_success: true
demos:
  episodes: 60
  workers: 2
  seed: 0
  max_attempts_factor: 2.0
  lanes_per_layout: 4
  dataset: ''
data:
  action_source: tcp_target
  cameras:
  - rgb_wrist
  - rgb_third
  calib_fraction: 0.2
  heldout_fraction: 0.0
  obs_noise_std: 0.0
  start_batch_fraction: 0.5
  start_window_s: 0.3
  wrench_noise_std: 0.0
  end_at_success: true
  end_at_retract: false
  retract_speed: 0.002
  wrench_deadband: 0.0
model:
  obs: lowdim
  d_model: 128
  n_layers: 4
  n_heads: 4
  ffn_mult: 4
  dropout: 0.0
  cnn_widths:
  - 16
  - 32
  - 64
  image_token_grid: 3
  gru_hidden: 64
  action_dim: 9
  timing:
    obs_steps: 2
    horizon_h: 48
    horizon_l: 16
    stride_l: 3
    exec_h: 30
    exec_l: 10
    latency_steps_h: 1
    latency_steps_l: 1
    force_warmup: 6
  diffusion:
    num_train_steps: 100
    schedule: squaredcos_cap_v2
    ddim_steps: 10
    min_noise_std: 0.001
    loss_weighting: min_snr
    min_snr_gamma: 5.0
stage1:
  optim:
    steps: 10000
    batch_size: 64
    lr: 0.0003
    weight_decay: 0.001
    warmup_steps: 300
    ema_decay: 0.999
    grad_clip: 1.0
    seed: 1
    ckpt_every: 500
    log_every: 25
    threads: 2
    device: cpu
stage2:
  num_samples: 8
  gamma: 1.0
  alpha: 1.0
  e_reference: mean
  tau: 3.5
  d_model: 64
  n_layers: 1
  n_heads: 4
  optim:
    steps: 400
    batch_size: 64
    lr: 0.001
    weight_decay: 0.001
    warmup_steps: 20
    ema_decay: 0.999
    grad_clip: 1.0
    seed: 0
    ckpt_every: 100000
    log_every: 20
    threads: 2
    device: cpu
stage3:
  grid:
  - 99
  - 79
  - 59
  - 39
  - 19
  - 0
  lambda_mcd: 1.0
  lambda_srl: 1.0
  target_ema: 0.95
  optim:
    steps: 1500
    batch_size: 64
    lr: 0.0001
    weight_decay: 0.001
    warmup_steps: 100
    ema_decay: 0.999
    grad_clip: 1.0
    seed: 0
    ckpt_every: 250
    log_every: 25
    threads: 2
    device: cpu
eval:
  trials: 20
  seed_start: 10000
  latency: measured
  latency_s: null
  latency_profile: ''
  mode_policy: adaptive
  physics_shift: 0.0
  weights: float32
baselines:
  consistency:
    sigma_data: 0.5
    grid_steps: 20
    target_ema: 0.95
    init_from_teacher: true
  dp:
    width_mult:
    - 0.5
    - 1.0
    kernel_size: 5
    n_groups: 8
    ddim_steps: 10
    clip_sample: 1.0
  hf_alone:
    h_steps: 1
  hf_distilled:
    h_steps: 1
  implicit_rdp:
    frequency: h
    ddim_steps: 10
  meanflow:
    interval_fraction: 0.25
    time_mean: -0.4
    time_std: 1.0
  rdp:
    latent_steps: 12
    latent_dim: 4
    width_mult:
    - 0.5
    - 1.0
    decoder_hidden: 64
    kernel_size: 5
    n_groups: 8
    ddim_steps: 10
    recon_weight: 1.0
    diffusion_weight: 1.0
  regression:
    frequency: h
  wrench_blind:
    frequency: h
    ddim_steps: 10
runtime:
  tau: null
  mode_policy: null
  ddim_steps: null
  h_steps: null
  threads: null
