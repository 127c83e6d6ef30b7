"""The registry's policy factory for FA-RDP: a trained run folder -> the Alg. 1 runtime policy."""
from __future__ import annotations


def policy_from_run(run_dir, cfg=None, seed: int = 0):
    from fardp.policies.fardp.runtime import FARDPPolicy

    if cfg is None:
        return FARDPPolicy.from_run(run_dir, seed=seed)
    return FARDPPolicy.from_run(run_dir, mode_policy=cfg.eval.mode_policy, seed=seed, threads=cfg.stage1.threads)
