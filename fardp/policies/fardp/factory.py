"""The registry's policy factory for FA-RDP: a trained run folder -> the Alg. 1 runtime policy."""
from __future__ import annotations


def policy_from_run(run_dir, cfg=None, seed: int = 0):
    from fardp.policies.fardp.runtime import FARDPPolicy

    mode = cfg.eval.mode_policy if cfg is not None else "adaptive"
    return FARDPPolicy.from_run(run_dir, mode_policy=mode, seed=seed)
