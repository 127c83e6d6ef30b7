"""Diffusion Policy at run time: open-loop chunks. At a slow tick the 10 Hz chunk is sampled once from the
slow observation; the next h_e^l = 10 control steps execute its actions by the clock without re-planning
and without reading the wrench."""
from __future__ import annotations

import time

import numpy as np
import torch

from fardp.geometry import absolute_pose
from fardp.interfaces import GRID_HZ, PolicyStep
from fardp.policies.chunking import due_index
from fardp.policies.fardp.obs_adapter import ObsAdapter
from fardp.policies.noise import trial_generator

MODE = "l"  # DP runs on the 10 Hz grid


class DPPolicy:
    def __init__(self, model, normalizer, cameras=("rgb_wrist", "rgb_third"), seed: int = 0, threads: int = 1):
        self.model = model.eval()
        self.tm = model.cfg.timing
        self.adapter = ObsAdapter(model.cfg, normalizer, tuple(cameras))
        self.nz, self.seed, self.threads = normalizer, seed, threads
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        self.gen = trial_generator(self.seed, seed, getattr(self, "gen", None))
        self.actions: np.ndarray | None = None  # (H_l, 9) unnormalised relative actions of the current chunk
        self.step = 0

    @torch.no_grad()
    def act(self, obs: dict) -> PolicyStep:
        torch.set_num_threads(self.threads)
        t_call = time.perf_counter()
        slow_tick = self.actions is None or self.step >= self.tm.exec_steps(MODE)
        if slow_tick:
            batch, t0, self.ref = self.adapter.slow_batch(obs)  # 1. slow observation (never the wrench)
            noise = torch.randn(1, self.tm.horizon(MODE), self.model.cfg.action_dim, generator=self.gen)
            chunk = self.model.sample_chunk(batch, noise)  # 2. one DDIM sampling per chunk
            self.actions = self.nz.unnormalize("action", chunk[0]).numpy().astype(np.float64)
            self.t_start, self.step = self.adapter.chunk_start(t0), 0
        i = due_index(self.tm, MODE, self.t_start, float(obs["t"]))  # 3. the action due now, open loop
        self.step += 1
        info = {"mode": MODE, "slow_tick": float(slow_tick), "chunk_index": float(i),
                "inference_s": time.perf_counter() - t_call}
        return PolicyStep(target=absolute_pose(self.ref, self.actions[i]), hold=self.tm.stride(MODE) / GRID_HZ, info=info)


def policy_from_run(run_dir, cfg=None, seed: int = 0):
    from fardp.policies.backbone import load_run_model

    model, nz, cfg = load_run_model(run_dir, "dp")
    return DPPolicy(model, nz, cameras=cfg.data.cameras, seed=seed, threads=cfg.stage1.threads)
