"""High-frequency alone: the Stage 1 FA-RDP network (trained jointly on both modes, Eq. 4) run in mode h
with one undistilled call at k = K per control step. DESIGN.md §4b: the x-prediction at k = K is
essentially untrained under the eps-loss, which is the gap Stage 3 closes (paper Table III)."""
from __future__ import annotations

from fardp.policies.backbone import fixed_mode_policy


def policy_from_run(run_dir, cfg=None, seed: int = 0):
    from fardp.policies.weights import load_fardp_network
    from fardp.rundir import as_rundir

    teacher, nz, cfg, _ = load_fardp_network(as_rundir(run_dir).find("stage1"))
    return fixed_mode_policy(teacher, nz, cfg, "h", seed=seed, steps=cfg.baselines.hf_alone.h_steps)
