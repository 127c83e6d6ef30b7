# Issue 42: does the headline survive new networks and a new seed block? Protocol v2 frozen exactly as
# campaigns/retest_v4.yaml has it (preset, overrides, per-task overrides, demos, latency, τ rule), committed
# before any of its numbers is seen and not changed after. Three trainings per (row, task): training seed 0 is
# the re-test's network, 1 and 2 are new, same demos and budget. Every network is evaluated on the final block
# and on the confirmation block, which no setting has seen.
name: replicates_v1
protocol: v2
description: >-
  FA-RDP (with HF alone and HF-distilled alone on its runs), ImplicitRDP and RDP, three training seeds each,
  100 trials per network on the final block 30000-30099 and on the confirmation block 40000-40099.
preset: cpu-small
tasks: [dual_box_flip, dual_switch_toggle, dual_button_press]
overrides:
  - demos.lanes_per_layout=4
  - data.start_batch_fraction=0.5
  - model.diffusion.loss_weighting=min_snr
  - data.end_at_success=true
  - stage1.optim.steps=10000
task_overrides:
  dual_box_flip: [data.end_at_retract=true]
demos:
  dual_box_flip: {seed: 0, episodes: 60, sha256: 7fd62edbaf9b6a27cca48cfb165bd4f863119495207845bf89999494d03daa0a}
  dual_switch_toggle: {seed: 0, episodes: 60, sha256: be5891b5582435361bf5c1ef7e6a94ee9ccb36db37ba0d29d22670b255b03b1c}
  dual_button_press: {seed: 0, episodes: 60, sha256: 659c85649c4cd4a604947eab9d4679385b8fa2efddee43618df5b3540532a5dd}
rows:
  rdp: {method: rdp}
  implicit_rdp: {method: implicit_rdp}
  fardp: {method: fardp}
  hf_distilled: {method: hf_distilled, shares: fardp}
  hf_alone: {method: hf_alone, shares: fardp}
train_seeds: [0, 1, 2]
blocks:
  final: {start: 30000, trials: 100}
  confirmation: {start: 40000, trials: 100}
latency: profile
calibration:
  taus: [1.5, 2.5, 3.5, 5.0, 8.0]
  trials: 60
  start: 20000
  rule: best_success_then_h_share
float16_rows: [fardp, implicit_rdp]
# TOST margin of the equivalence claims, declared before the run: +-10 points. Why 10: the paper's claims are
# differences of 10 points and more (FA-RDP over ImplicitRDP, switching over HF-distilled alone), so a gap
# inside +-10 is one the paper would not call a win; and with 3 networks x 100 trials x 3 tasks per row and
# block (900 paired trials) a TOST at alpha 0.05 can reach that margin at the observed rates (about 40-60%),
# where a tighter one (+-5) would need several times the trials.
equivalence_margin: 0.10
