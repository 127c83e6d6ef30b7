"""The registry's policy factory for FA-RDP: a trained run folder -> the Alg. 1 runtime policy."""
from __future__ import annotations


def policy_from_run(run_dir, cfg=None, seed: int = 0, mode_policy=..., tau=None):
    """``mode_policy``: adaptive / l / h; left out, the config's ``eval.mode_policy``; None, the run decides
    (adaptive with a Stage 2 indicator, else its one mode). ``tau``: None, the run's calibration or Stage 2."""
    from fardp.policies.fardp.runtime import FARDPPolicy

    kw = {} if cfg is None else {"threads": cfg.stage1.threads}
    if mode_policy is ...:
        mode_policy = None if cfg is None else cfg.eval.mode_policy
    if mode_policy is not None:
        kw["mode_policy"] = mode_policy
    if tau is not None:
        kw["tau"] = tau
    return FARDPPolicy.from_run(run_dir, seed=seed, **kw)
