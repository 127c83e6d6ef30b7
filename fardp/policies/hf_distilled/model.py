"""High-frequency distilled alone: the Stage 3 (MCD) student in mode h at every slow tick, without the
Stage 2 indicator (no switch to the low-frequency sampler when the scene is ambiguous)."""
from __future__ import annotations

from fardp.policies.backbone import fixed_mode_policy


def policy_from_run(run_dir, cfg=None, seed: int = 0):
    from fardp.training.baseline import find_checkpoint
    from fardp.training.stage1 import load_stage1
    from fardp.training.stage3 import load_student

    teacher, nz, cfg, _ = load_stage1(find_checkpoint(run_dir, "stage1", "stage1.pt"))
    student, _ = load_student(find_checkpoint(run_dir, "stage3", "stage3.pt"))
    return fixed_mode_policy(teacher, nz, cfg, "h", seed=seed, steps=cfg.baselines.hf_distilled.h_steps,
                             student=student)
