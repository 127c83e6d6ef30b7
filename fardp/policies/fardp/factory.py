"""The registry's policy factory for FA-RDP: a trained run folder -> the Alg. 1 runtime policy."""
from __future__ import annotations


def policy_from_run(run_dir, cfg=None, seed: int = 0, mode_policy=..., tau=None, ddim_steps=None, h_steps=None,
                    threads=None):
    """The run-time options (as :func:`fardp.policies.runtime_config.settle_runtime` settled them, or a
    caller's):

    ``mode_policy``: adaptive / l / h; left out, the config's ``eval.mode_policy``; None, the run decides
    (adaptive with a Stage 2 indicator, else its one mode). ``tau``: None, the run's (calibration, else Stage 2's).
    ``ddim_steps`` / ``h_steps`` / ``threads``: None, the model's / one call / Stage 1's threads."""
    from fardp.policies.fardp.runtime import FARDPPolicy

    kw = {} if cfg is None else {"threads": cfg.stage1.optim.threads}
    if mode_policy is ...:
        mode_policy = None if cfg is None else cfg.eval.mode_policy
    given = {"mode_policy": mode_policy, "tau": tau, "ddim_steps": ddim_steps, "h_steps": h_steps, "threads": threads}
    kw.update({k: v for k, v in given.items() if v is not None})
    return FARDPPolicy.from_run(run_dir, seed=seed, **kw)
