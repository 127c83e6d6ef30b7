"""Scripted sim demonstrations for the baseline tests and benchmark.

Uses ``fardp.sim.demos.collect_demos`` when the sim branch provides it; until then a minimal stand-in
records the scripted demonstrator through the rollout harness's recorder hook and keeps the successful
episodes (same streams, same dataset format)."""
from __future__ import annotations

from collections import defaultdict
from dataclasses import replace
from pathlib import Path

import numpy as np

RATES = {"wrench": 30.0, "tcp_pose": 30.0, "tcp_target": 30.0, "rgb_wrist": 10.0, "rgb_third": 10.0, "lowdim": 10.0}


class _Recorder:
    def reset(self) -> None:
        self.t, self.data = defaultdict(list), defaultdict(list)

    def add(self, stream: str, t: float, sample) -> None:
        if self.t[stream] and t <= self.t[stream][-1]:
            return  # a repeated timestamp would break the episode format
        self.t[stream].append(float(t))
        self.data[stream].append(np.array(sample, copy=True))

    def streams(self) -> dict:
        out = {}
        for name, ts in self.t.items():
            d = np.stack(self.data[name])
            out[name] = (np.asarray(ts), d if name.startswith("rgb") else d.astype(np.float32), RATES[name])
        return out


def record_demos(task: str, out: str | Path, episodes: int, sim_cfg=None, seed: int = 0) -> Path:
    from fardp.sim.config import SimConfig

    sim_cfg = sim_cfg or SimConfig(cameras=False)
    try:
        from fardp.sim.demos import collect_demos
    except ImportError:
        collect_demos = None
    if collect_demos is not None:
        collect_demos(task, out, episodes, workers=1, seed=seed, sim=sim_cfg, progress=False)
        return Path(out)
    from fardp.data.episodes import EpisodeDatasetWriter
    from fardp.eval.rollout import rollout
    from fardp.sim.demonstrator import ScriptedDemonstrator
    from fardp.sim.env import make_env

    env = make_env(task, replace(sim_cfg, end_on_success=False))  # demos include the retract
    writer = EpisodeDatasetWriter(out, task=env.task.name)
    kept, s = 0, seed * 1_000_003
    try:
        while kept < episodes and s < seed * 1_000_003 + 3 * episodes:
            rec = _Recorder()
            demo = ScriptedDemonstrator(env, seed=s)
            trial = rollout(demo, env, latency=0.0, seed=s, recorder=rec, method="scripted")
            if trial.outcome == "success":
                writer.write_episode(rec.streams(), {"seed": s, "lane": trial.lane, "source": "sim"})
                kept += 1
            s += 1
    finally:
        env.close()
    return Path(out)
