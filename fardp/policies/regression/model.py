"""Regression Policy w/ Force: the FA-RDP Transformer, force tokens and causal mask unchanged, trained with
an MSE objective to output the 30 Hz chunk directly. Its action-token input is a constant query (zeros,
at a fixed timestep) instead of a noisy chunk, so it is deterministic and, on multimodal demonstrations,
converges to their mean."""
from __future__ import annotations

import torch
import torch.nn.functional as F

from fardp.policies.backbone import CHUNK_KEYS, AppendThenSample, fixed_mode_policy, load_run_model
from fardp.policies.common.transformer import ForceContext, VisualForceTransformer

QUERY_TIMESTEP = 0  # the timestep embedding the (noise-free) query is presented with


class RegressionModel(AppendThenSample, VisualForceTransformer):
    frequency = "h"

    @classmethod
    def build(cls, cfg, lowdim_dim: int, n_cameras: int, teacher=None) -> "RegressionModel":
        model = cls(cfg.model, lowdim_dim=lowdim_dim, n_cameras=n_cameras)
        model.frequency = cfg.baselines.regression.frequency
        return model

    def predict(self, fctx: ForceContext, n: int, mode: str) -> torch.Tensor:
        """The first n actions of the chunk (B, n, Da) from the zero query."""
        B = fctx.kv[0].k.shape[0]
        query = torch.zeros(B, n, self.cfg.action_dim)
        return self.denoise(fctx, query, QUERY_TIMESTEP, mode)

    def compute_loss(self, batch: dict, generator: torch.Generator | None = None) -> tuple[torch.Tensor, dict]:
        action_key, wrench_key = CHUNK_KEYS[self.frequency]
        action = batch[action_key]  # (B, H, Da)
        fctx = self.encode_force(self.encode_slow(batch), batch[wrench_key], self.frequency)
        loss = F.mse_loss(self.predict(fctx, action.shape[1], self.frequency), action)
        return loss, {"loss": loss.item()}

    @torch.no_grad()
    def sample(self, fctx: ForceContext, a_K: torch.Tensor, mode: str, steps: int) -> torch.Tensor:
        """The runtime's per-step call: the noise is ignored, the regression output is returned."""
        return self.predict(fctx, a_K.shape[1], mode)


def policy_from_run(run_dir, cfg=None, seed: int = 0):
    model, nz, cfg = load_run_model(run_dir, "regression")
    return fixed_mode_policy(model, nz, cfg, cfg.baselines.regression.frequency, seed=seed, steps=1)
