"""High-frequency distilled alone: the Stage 3 (MCD) student in mode h at every slow tick, without the
Stage 2 indicator (no switch to the low-frequency sampler when the scene is ambiguous)."""
from __future__ import annotations

from fardp.policies.backbone import fixed_mode_policy


def policy_from_run(run_dir, cfg=None, seed: int = 0):
    from fardp.policies.weights import load_network
    from fardp.rundir import as_rundir

    run = as_rundir(run_dir)
    teacher, nz, cfg, _ = load_network(run.find("stage1"))
    student, _, _, _ = load_network(run.find("stage3"))
    return fixed_mode_policy(teacher, nz, cfg, "h", seed=seed, steps=cfg.baselines.hf_distilled.h_steps,
                             student=student)
