"""RDP at run time: at a slow tick the latent is sampled once from the slow observation; at every 30 Hz
control step the fast decoder turns it and the newest wrench samples into the action due now."""
from __future__ import annotations

import time

import numpy as np
import torch

from fardp.geometry import absolute_pose
from fardp.interfaces import GRID_HZ, PolicyStep
from fardp.policies.chunking import due_index
from fardp.policies.fardp.obs_adapter import ObsAdapter
from fardp.policies.noise import trial_generator

MODE = "h"  # the fast decoder runs on the 30 Hz grid


class RDPPolicy:
    def __init__(self, model, normalizer, cameras=("rgb_wrist", "rgb_third"), seed: int = 0, threads: int = 1):
        self.model = model.eval()
        self.tm = model.cfg.timing
        self.adapter = ObsAdapter(model.cfg, normalizer, tuple(cameras))
        self.nz, self.seed, self.threads = normalizer, seed, threads
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        self.gen = trial_generator(self.seed, seed, getattr(self, "gen", None))
        self.latent: torch.Tensor | None = None  # (1, L, Dz) of the current chunk
        self.step = 0

    @torch.no_grad()
    def act(self, obs: dict) -> PolicyStep:
        torch.set_num_threads(self.threads)
        t_call = time.perf_counter()
        slow_tick = self.latent is None or self.step >= self.tm.exec_steps(MODE)
        if slow_tick:  # 1. slow policy: one latent per chunk
            batch, t0, self.ref = self.adapter.slow_batch(obs)
            r = self.model.rcfg
            noise = torch.randn(1, r.latent_steps, r.latent_dim, generator=self.gen)
            self.latent = self.model.sample_latent(batch, noise)
            self.t_start, self.step = self.adapter.chunk_start(t0), 0
        i = due_index(self.tm, MODE, self.t_start, float(obs["t"]))
        wrench = self.adapter.wrench(obs, self.t_start, MODE, i + 1)  # 2. the newest wrench, (1, W + i + 1, 6)
        a = self.model.decode(self.latent, wrench)[0, -1]  # 3. fast decoder: the action due now
        self.step += 1
        action = self.nz.unnormalize("action", a).numpy().astype(np.float64)
        info = {"mode": MODE, "slow_tick": float(slow_tick), "chunk_index": float(i),
                "inference_s": time.perf_counter() - t_call}
        return PolicyStep(target=absolute_pose(self.ref, action), hold=self.tm.stride(MODE) / GRID_HZ, info=info)


def policy_from_run(run_dir, cfg=None, seed: int = 0):
    from fardp.policies.backbone import load_run_model

    model, nz, cfg = load_run_model(run_dir, "rdp")
    return RDPPolicy(model, nz, cameras=cfg.data.cameras, seed=seed, threads=cfg.stage1.threads)
