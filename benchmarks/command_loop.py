"""Period jitter of the real-clock 100 Hz command thread while the policy thread runs a model.

The robot is a loopback stand-in (its state is the last command plus sensor-like noise, stamped on the
host clock), so the numbers are those of the runtime itself: the command thread, the policy thread
running FA-RDP's Alg. 1 on the ``cpu-small`` model (random weights unless --policy names a trained run;
the cost is the same), and the Python GIL they share. Three phases: no policy, the policy in mode l
(10-step DDIM at 10 Hz) and in mode h (one call at 30 Hz). Prints one JSON line: per phase, the median
and p99 of |period - 10 ms|, the median period, skipped ticks and the policy's mean latency.

    python benchmarks/command_loop.py [--seconds 10] [--preset cpu-small] [--policy RUN]
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import threading

import numpy as np
import torch

from fardp.interfaces import CAMERA_HZ, PolicyStep
from fardp.robot.base import Frame, RobotState, now
from fardp.robot.trial import TrialConfig, run_trial
from fardp.vocabulary.tasks import BUTTON_PRESS

HOME = np.array([0.4, 0.0, 0.3, 1.0, 0.0, 0.0, 0.0])


class LoopbackRobot:
    name = "loopback"

    def __init__(self):
        self.pose = HOME.copy()
        self.rng = np.random.default_rng(0)
        self.lock = threading.Lock()
        self.t_frame = -1.0

    def start(self):
        pass

    def stop(self):
        pass

    def emergency_stop(self):
        pass

    def state(self):
        with self.lock:
            p = self.pose.copy()
        return RobotState(t=now(), tcp_pose=p, wrench=self.rng.normal(0, 0.2, 6))

    def frames(self):
        t = now()
        if t - self.t_frame >= 1 / CAMERA_HZ:
            self.t_frame = t
        return {"lowdim": Frame(self.t_frame, np.zeros(13, np.float32))}

    def send_pose(self, pose):
        with self.lock:
            self.pose = np.asarray(pose, dtype=np.float64).copy()


class Idle:
    def reset(self, seed=None):
        pass

    def act(self, obs):
        return PolicyStep(target=obs["tcp_pose"], hold=0.1)


def cpu_small_policy(preset: str, mode: str, run: str | None):
    from fardp.data.windows import Normalizer
    from fardp.experiment import load_experiment
    from fardp.policies.fardp.model import FARDPModel
    from fardp.policies.fardp.runtime import FARDPPolicy

    if run:
        return FARDPPolicy.from_run(run, mode_policy=mode)
    cfg = load_experiment(preset)
    torch.manual_seed(0)
    teacher = FARDPModel(cfg.model, lowdim_dim=13, n_cameras=len(cfg.data.cameras))
    student = FARDPModel(cfg.model, lowdim_dim=13, n_cameras=len(cfg.data.cameras)) if mode == "h" else None
    z9, o9 = np.zeros(9), np.ones(9)
    scale = o9.copy()
    scale[:3] = 0.002  # random weights: keep the targets near the TCP
    nz = Normalizer({"action": {"shift": z9, "scale": scale}, "proprio": {"shift": z9, "scale": o9},
                     "wrench": {"shift": np.zeros(6), "scale": np.ones(6)},
                     "lowdim": {"shift": np.zeros(13), "scale": np.ones(13)}})
    return FARDPPolicy(teacher, nz, cameras=cfg.data.cameras, student=student, mode_policy=mode)


def phase(policy, seconds: float) -> dict:
    res = run_trial(LoopbackRobot(), policy, TrialConfig(task=BUTTON_PRESS, max_seconds=seconds))
    r = res.record
    loop = r.info["command_loop"]
    return {"err_median_ms": round(loop["err_median_s"] * 1e3, 3), "err_p99_ms": round(loop["err_p99_s"] * 1e3, 3),
            "period_median_ms": round(loop["period_median_s"] * 1e3, 3), "ticks": loop["ticks"],
            "skipped_ticks": loop["overruns"], "policy_calls": r.info["policy_calls"],
            "policy_latency_mean_ms": round(r.info["latency_mean_s"] * 1e3, 2),
            **({"abort_reason": r.abort_reason} if r.abort_reason else {})}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=10.0, help="seconds per phase [10]")
    ap.add_argument("--preset", default="cpu-small")
    ap.add_argument("--policy", default=None, help="a trained run folder instead of random cpu-small weights")
    a = ap.parse_args()
    out = {"benchmark": "command_loop", "preset": a.preset, "trained": bool(a.policy), "rate_hz": 100,
           "seconds_per_phase": a.seconds, "host": platform.node(), "cpus": os.cpu_count(),
           "loadavg_1m": round(os.getloadavg()[0], 2), "torch_threads": 1}
    out["no_policy"] = phase(Idle(), a.seconds)
    for mode in ("l", "h"):
        out[f"policy_mode_{mode}"] = phase(cpu_small_policy(a.preset, mode, a.policy), a.seconds)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
