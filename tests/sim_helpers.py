"""Shared helpers of the sim tests (not a test module)."""
from __future__ import annotations

import numpy as np

from fardp.eval import rollout
from fardp.sim.config import SimConfig
from fardp.sim.demonstrator import ScriptedDemonstrator
from fardp.sim.env import make_env
from fardp.sim.replay import RecordingPolicy

TASKS = ("dual_box_flip", "dual_switch_toggle", "dual_button_press")


def lowdim_env(task: str, **kw):
    return make_env(task, SimConfig(cameras=False, **kw))


def record_demo(task: str, seed: int, lane: str, **options):
    """Run the scripted demonstrator to its end (retract included); return (trial, targets (N, 7), hold)."""
    env = lowdim_env(task, end_on_success=False)
    rec = RecordingPolicy(ScriptedDemonstrator(env, lane=lane, seed=seed))
    trial = rollout(rec, env, latency=0.0, seed=seed, options=options or None)
    return trial, np.asarray(rec.targets), rec.holds[0]
