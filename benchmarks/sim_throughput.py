"""Simulation throughput on this machine; prints one JSON line.

- physics_steps_per_s: raw mj_step rate of a task model (tool at rest against nothing)
- rtf_no_cameras / rtf_cameras: real-time factor of the full env loop (100 Hz command layer, sensor
  model, outcome rules) under the scripted demonstrator, without and with the two 96 px cameras at 10 Hz
- demo_episodes_per_s_1_worker / _2_workers: `collect_demos` throughput (low-dim, process pool)

usage: MUJOCO_GL=egl python benchmarks/sim_throughput.py [--task dual_button_press] [--episodes 8]
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import mujoco  # noqa: E402

from fardp.eval import rollout  # noqa: E402
from fardp.sim.config import SimConfig  # noqa: E402
from fardp.sim.demonstrator import ScriptedDemonstrator  # noqa: E402
from fardp.vocabulary.tasks import BUTTON_PRESS  # noqa: E402
from fardp.rigs.demos import collect_demos  # noqa: E402
from fardp.sim.env import make_env  # noqa: E402


def physics_rate(task: str, steps: int = 20000) -> float:
    env = make_env(task, SimConfig(cameras=False))
    env.reset(seed=0)
    m, d = env.model, env.data
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(m, d)
    return steps / (time.perf_counter() - t0)


def realtime_factor(task: str, cameras: bool, episodes: int) -> float:
    env = make_env(task, SimConfig(cameras=cameras, image_size=96))
    sim_s, wall = 0.0, 0.0
    for s in range(episodes):
        t0 = time.perf_counter()
        trial = rollout(ScriptedDemonstrator(env, seed=s), env, latency=0.0, seed=s)
        wall += time.perf_counter() - t0
        sim_s += trial.duration_s
    env.close()
    return sim_s / wall


def demo_rate(task: str, episodes: int, workers: int) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        r = collect_demos(task, Path(tmp) / "d.zarr", episodes, workers=workers, sim=SimConfig(cameras=False),
                          progress=False)
    return r["episodes"] / r["wall_s"]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", default=BUTTON_PRESS)
    p.add_argument("--episodes", type=int, default=8, help="episodes per measurement")
    a = p.parse_args()
    out = {
        "benchmark": "sim_throughput", "task": a.task, "mujoco": mujoco.__version__, "cpus": os.cpu_count(),
        "physics_steps_per_s": round(physics_rate(a.task)),
        "rtf_no_cameras": round(realtime_factor(a.task, False, a.episodes), 1),
        "rtf_cameras": round(realtime_factor(a.task, True, max(2, a.episodes // 2)), 1),
        "demo_episodes_per_s_1_worker": round(demo_rate(a.task, a.episodes, 1), 2),
        "demo_episodes_per_s_2_workers": round(demo_rate(a.task, 2 * a.episodes, 2), 2),
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
