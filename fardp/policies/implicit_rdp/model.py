"""ImplicitRDP: the shared visual-force Transformer (FA-RDP's backbone) trained at one fixed frequency (Eq. 3 for that mode only) and run
with consistent inference: at every control step the cached A_K prefix is denoised with k DDIM steps."""
from __future__ import annotations

import torch

from fardp.policies.backbone import CHUNK_KEYS, fixed_mode_policy, load_run_model
from fardp.policies.common.transformer import VisualForceTransformer


class ImplicitRDPModel(VisualForceTransformer):
    SECTION = "implicit_rdp"  # its sub-config under ``baselines`` (a subclass names its own)

    @classmethod
    def build(cls, cfg, lowdim_dim: int, n_cameras: int, teacher=None) -> "ImplicitRDPModel":
        model = cls(cfg.model, lowdim_dim=lowdim_dim, n_cameras=n_cameras)
        model.frequency = getattr(cfg.baselines, cls.SECTION).frequency
        return model

    frequency = "h"

    def compute_loss(self, batch: dict, generator: torch.Generator | None = None) -> tuple[torch.Tensor, dict]:
        action_key, wrench_key = CHUNK_KEYS[self.frequency]
        loss = self.diffusion_loss(self.encode_slow(batch), batch[action_key], batch[wrench_key], self.frequency,
                                   generator)
        return loss, {"loss": loss.item()}


def policy_from_run(run_dir, cfg=None, seed: int = 0, method: str = "implicit_rdp"):
    model, nz, cfg = load_run_model(run_dir, method)
    bcfg = getattr(cfg.baselines, method)
    return fixed_mode_policy(model, nz, cfg, bcfg.frequency, seed=seed, steps=bcfg.ddim_steps)
