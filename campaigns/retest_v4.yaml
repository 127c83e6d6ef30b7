# The re-test of the paper's Tables I-III and the ablations under protocol v2 (docs/protocol.md), as it stands:
# the spec of benchmarks/results/retest_v4.json. Frozen: tests/test_campaign_spec.py checks that every cell of
# this file resolves to the config its committed cell was made under, so nothing drifts.
name: retest_v4
protocol: v2
description: >-
  Tables I-III and the ablations (force input, the paper's Eq. 3 loss), every row on the same demos, budget and
  settings; 100 trials per cell on the final block, charged from the committed latency profile.
preset: cpu-small
tasks: [dual_box_flip, dual_switch_toggle, dual_button_press]   # the docs' column order
# the re-test's list, the same for every row (a setting that helps one method is in it for all or for none)
overrides:
  - demos.lanes_per_layout=4
  - data.start_batch_fraction=0.5
  - model.diffusion.loss_weighting=min_snr
  - data.end_at_success=true
  - stage1.optim.steps=10000
# a data setting that belongs to a task, decided on development seeds (docs/protocol.md, changelog 2026-12-17, `ed52829`)
task_overrides:
  dual_box_flip: [data.end_at_retract=true]
# the scripted demonstrator's demos, 60 per task, recorded with seed 0; their sha256 as retest_v4.json records them
demos:
  dual_box_flip: {seed: 0, episodes: 60, sha256: 7fd62edbaf9b6a27cca48cfb165bd4f863119495207845bf89999494d03daa0a}
  dual_switch_toggle: {seed: 0, episodes: 60, sha256: be5891b5582435361bf5c1ef7e6a94ee9ccb36db37ba0d29d22670b255b03b1c}
  dual_button_press: {seed: 0, episodes: 60, sha256: 659c85649c4cd4a604947eab9d4679385b8fa2efddee43618df5b3540532a5dd}
# rows in the docs' order; a variant is a method with extra overrides; HF alone and HF-distilled alone evaluate
# FA-RDP's run, Consistency distils its Stage 1
rows:
  dp: {method: dp}
  rdp: {method: rdp}
  implicit_rdp: {method: implicit_rdp}
  regression: {method: regression}
  fardp: {method: fardp}
  hf_distilled: {method: hf_distilled, shares: fardp}
  hf_alone: {method: hf_alone, shares: fardp}
  meanflow: {method: meanflow}
  consistency: {method: consistency, shares: fardp}
  wrench_blind: {method: wrench_blind}
  fardp_eq3:
    method: fardp
    label: FA-RDP, Eq. 3 loss (no Min-SNR)
    overrides: [model.diffusion.loss_weighting=eps]   # Eq. 3 as written
train_seeds: [0]   # one network per cell (stage1.optim.seed 0): the re-test measured evaluation noise only
blocks:
  final: {start: 30000, trials: 100}
latency: profile   # benchmarks/results/latency_profile.json
calibration:       # τ of FA-RDP's rows on 60 calibration seeds per threshold; the best success rate wins
  taus: [1.5, 2.5, 3.5, 5.0, 8.0]
  trials: 60
  start: 20000
  rule: best_success_then_h_share
float16_rows: [fardp, implicit_rdp]   # evaluated from the committed float16 weights (benchmarks/checkpoints)
# no equivalence_margin: this spec was written after the re-test's numbers were seen, so no margin was declared
# before its run; its "MeanFlow ~ Consistency" claim keeps the interval rule of fardp.eval.verdicts (+-10 points)
