"""FA-RDP's network (paper §IV-A): the shared multi-frequency visual-force Transformer
(:mod:`fardp.policies.common.transformer`) trained on the joint multi-frequency objective (Eq. 4)."""
from __future__ import annotations

import torch

from fardp.data.windows import ACTION_H, ACTION_L, WRENCH_H, WRENCH_L
from fardp.policies.common.transformer import VisualForceTransformer


class FARDPModel(VisualForceTransformer):
    METHOD = "fardp"  # the registered method whose network this is (its checkpoints name it)

    def compute_loss(self, batch: dict, generator: torch.Generator | None = None) -> tuple[torch.Tensor, dict]:
        """Joint multi-frequency objective L_MF = L_eps^l + L_eps^h (Eq. 4); one slow encoding serves both."""
        ctx = self.encode_slow(batch)
        loss_l = self.diffusion_loss(ctx, batch[ACTION_L], batch[WRENCH_L], "l", generator)
        loss_h = self.diffusion_loss(ctx, batch[ACTION_H], batch[WRENCH_H], "h", generator)
        loss = loss_l + loss_h
        return loss, {"loss": loss.item(), "loss_l": loss_l.item(), "loss_h": loss_h.item()}
