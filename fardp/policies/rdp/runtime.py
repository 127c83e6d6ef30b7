"""RDP at run time: at a slow tick the latent is sampled once from the slow observation; at every 30 Hz
control step the fast decoder turns it and the newest wrench samples into the action due now."""
from __future__ import annotations

import numpy as np
import torch

from fardp.policies.chunking import ChunkedPolicy


class RDPPolicy(ChunkedPolicy):
    MODE = "h"  # the fast decoder runs on the 30 Hz grid

    def start_chunk(self, batch: dict) -> None:  # slow policy: one latent (1, L, Dz) per chunk
        r = self.model.rcfg
        self.latent = self.model.sample_latent(batch, torch.randn(1, r.latent_steps, r.latent_dim, generator=self.gen))

    def action_now(self, obs: dict, i: int) -> np.ndarray:
        wrench = self.adapter.wrench(obs, self.t_start, self.MODE, i + 1)  # the newest wrench, (1, W + i + 1, 6)
        a = self.model.decode(self.latent, wrench)[0, -1]  # fast decoder: the action due now
        return self.nz.unnormalize("action", a).numpy().astype(np.float64)


def policy_from_run(run_dir, cfg=None, seed: int = 0):
    from fardp.policies.backbone import load_run_model

    model, nz, cfg = load_run_model(run_dir, "rdp")
    return RDPPolicy(model, nz, cameras=cfg.data.cameras, seed=seed, threads=cfg.threads)
