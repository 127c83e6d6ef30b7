"""Diffusion Policy at run time: open-loop chunks. At a slow tick the 10 Hz chunk is sampled once from the
slow observation; the next h_e^l = 10 control steps execute its actions by the clock without re-planning
and without reading the wrench."""
from __future__ import annotations

import numpy as np
import torch

from fardp.policies.chunking import ChunkedPolicy


class DPPolicy(ChunkedPolicy):
    MODE = "l"  # DP runs on the 10 Hz grid

    def start_chunk(self, batch: dict) -> None:
        noise = torch.randn(1, self.tm.horizon(self.MODE), self.model.cfg.action_dim, generator=self.gen)
        chunk = self.model.sample_chunk(batch, noise)  # one DDIM sampling per chunk, from the slow observation
        self.actions = self.nz.unnormalize("action", chunk[0]).numpy().astype(np.float64)  # (H_l, 9)

    def action_now(self, obs: dict, i: int) -> np.ndarray:
        return self.actions[i]  # open loop: the wrench is never read


def policy_from_run(run_dir, cfg=None, seed: int = 0):
    from fardp.policies.backbone import load_run_model

    model, nz, cfg = load_run_model(run_dir, "dp")
    return DPPolicy(model, nz, cameras=cfg.data.cameras, seed=seed, threads=cfg.threads)
