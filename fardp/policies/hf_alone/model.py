"""High-frequency alone: the Stage 1 FA-RDP network (trained jointly on both modes, Eq. 4) run in mode h
with one undistilled call at k = K per control step. As docs/method.md says of the loss weighting, the
x-prediction at k = K is essentially untrained under the eps-loss, which is the gap Stage 3 closes (paper
Table III)."""
from __future__ import annotations

from fardp.policies.backbone import fixed_mode_policy


def policy_from_run(run_dir, cfg=None, seed: int = 0, h_steps: int | None = None):
    """``h_steps``: network calls per control step (a run-time option, ``runtime.h_steps`` / ``fardp eval
    --h-steps``); None, the config's ``baselines.hf_alone.h_steps`` (the passed run config's, else the one
    stored with Stage 1). More than one is DDIM in mode h at every control step: the undistilled teacher
    paying for its missing x-prediction at k = K with more calls instead of Stage 3."""
    from fardp.policies.weights import load_network
    from fardp.rundir import as_rundir

    teacher, nz, stored, _ = load_network(as_rundir(run_dir).find("stage1"))
    if h_steps is None:
        h_steps = (cfg or stored).baselines.hf_alone.h_steps
    if h_steps < 1:
        raise ValueError(f"h_steps must be at least 1, got {h_steps}")
    return fixed_mode_policy(teacher, nz, stored, "h", seed=seed, steps=h_steps)
