"""What the chunked baselines (DP, RDP) share with FA-RDP's runtime: the clock-based indexing of the action
due now (chunk index of 'now' since the chunk's first observation step, plus the latency steps), and the
slow-tick / control-step skeleton of ``act``. The slow tick comes by the clock: a chunk ends once its execution
window (h_e steps, 1 s) has passed in sim/robot time, whatever the number of calls it took."""
from __future__ import annotations

import time

import numpy as np
import torch

from fardp.geometry import absolute_pose
from fardp.interfaces import GRID_HZ, PolicyStep
from fardp.threads import threads_for
from fardp.timing import TimingConfig
from fardp.policies.common.obs_adapter import ObsAdapter
from fardp.policies.noise import trial_generator


def due_index(tm: TimingConfig, mode: str, t_start: float, t_now: float) -> int:
    dt = tm.stride(mode) / GRID_HZ
    now_idx = max(int(round((t_now - t_start) / dt)), tm.now_index(mode))
    return min(now_idx + tm.latency(mode), tm.horizon(mode) - 1)


class ChunkedPolicy:
    """A policy that samples something once per chunk at a slow tick and executes the chunk by the clock
    until its execution window has passed. Subclasses set ``MODE`` (the grid they run on) and implement ``start_chunk`` and
    ``action_now``."""

    MODE = "l"

    def __init__(self, model, normalizer, cameras=("rgb_wrist", "rgb_third"), seed: int = 0, threads: int = 1):
        self.model = model.eval()
        self.tm = model.cfg.timing
        self.adapter = ObsAdapter(model.cfg, normalizer, tuple(cameras))
        self.nz, self.seed, self.threads = normalizer, seed, threads_for(threads)
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        self.gen = trial_generator(self.seed, seed, getattr(self, "gen", None))
        self.in_chunk = False
        self.step = 0

    def start_chunk(self, batch: dict) -> None:
        """Sample what the chunk needs from the slow observation ``batch`` (uses ``self.gen``)."""
        raise NotImplementedError

    def action_now(self, obs: dict, i: int) -> np.ndarray:
        """The unnormalised relative action (9,) at chunk index ``i``."""
        raise NotImplementedError

    @torch.no_grad()
    def act(self, obs: dict) -> PolicyStep:
        torch.set_num_threads(self.threads)
        t_call = time.perf_counter()
        t_now = float(obs["t"])
        slow_tick = not self.in_chunk or self.tm.chunk_expired(self.MODE, self.t_first, t_now)  # by the clock
        if slow_tick:
            batch, t0, self.ref = self.adapter.slow_batch(obs)
            self.start_chunk(batch)
            self.t_start, self.t_first, self.step, self.in_chunk = self.adapter.chunk_start(t0), t_now, 0, True
        i = due_index(self.tm, self.MODE, self.t_start, t_now)
        action = self.action_now(obs, i)
        self.step += 1
        info = {"mode": self.MODE, "slow_tick": float(slow_tick), "chunk_index": float(i),
                "inference_s": time.perf_counter() - t_call}
        return PolicyStep(target=absolute_pose(self.ref, action), hold=self.tm.stride(self.MODE) / GRID_HZ, info=info)
