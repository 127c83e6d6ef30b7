"""Scripted sim demonstrations for the baseline tests and the paper-tables benchmark, recorded exactly as the
pipeline's ``demos`` stage records them (``fardp.rigs.demos.collect_demos``, the run's ``demos.*`` settings
included: a benchmark row that says ``demos.lanes_per_layout=4`` must be trained on four lanes per layout)."""
from __future__ import annotations

from pathlib import Path


def record_demos(task: str, out: str | Path, episodes: int, sim_cfg=None, seed: int = 0, demos_cfg=None) -> Path:
    """``episodes`` successful demos of ``task`` at ``out``; ``demos_cfg`` (a DemosConfig) gives the lanes per
    layout and the attempt budget (the defaults without one). Raises if too few demos succeeded."""
    from fardp.sim.config import DemosConfig, SimConfig
    from fardp.rigs.demos import collect_demos

    demos_cfg = demos_cfg or DemosConfig()
    r = collect_demos(task, out, episodes, workers=1, seed=seed, sim=sim_cfg or SimConfig(cameras=False),
                      progress=False, max_attempts_factor=demos_cfg.max_attempts_factor,
                      lanes_per_layout=demos_cfg.lanes_per_layout)
    if r["episodes"] < episodes:
        raise RuntimeError(f"{task}: only {r['episodes']} of {episodes} scripted demos succeeded")
    return Path(out)
