"""The wrench-blind network: every path by which the wrench reaches the Transformer (the force tokens of the
training loss, the appended tokens of a control step) sees zeros instead. The force tokens stay, so the
network, its token count and its latency are ImplicitRDP's; they only carry no force information."""
from __future__ import annotations

import torch

from fardp.policies.implicit_rdp import model as implicit_rdp
from fardp.policies.implicit_rdp.model import ImplicitRDPModel


class WrenchBlindModel(ImplicitRDPModel):
    SECTION = "wrench_blind"

    def extend_force(self, ctx, fctx, wrench_new: torch.Tensor, mode: str):
        return super().extend_force(ctx, fctx, torch.zeros_like(wrench_new), mode)

    def denoise_extending(self, ctx, fctx, wrench_new: torch.Tensor, a_k, k, mode: str, newest_only: bool = False):
        return super().denoise_extending(ctx, fctx, torch.zeros_like(wrench_new), a_k, k, mode, newest_only)

    def diffusion_loss(self, ctx, action, wrench: torch.Tensor, mode: str, generator=None):
        return super().diffusion_loss(ctx, action, torch.zeros_like(wrench), mode, generator)


def policy_from_run(run_dir, cfg=None, seed: int = 0):
    return implicit_rdp.policy_from_run(run_dir, cfg, seed=seed, method="wrench_blind")
