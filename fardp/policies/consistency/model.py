"""Consistency Policy: consistency distillation (Song et al. 2023) of the Stage 1 FA-RDP teacher in mode h,
with EDM preconditioning, one network call at inference.

The teacher is a VP diffusion model (A_k = sqrt(ab_k) x + sqrt(1 - ab_k) eps); in EDM's variance-exploding
form x_sigma = A_k / sqrt(ab_k) with sigma_k = sqrt((1 - ab_k) / ab_k), and one teacher DDIM (eta = 0)
transition k -> r is exactly an Euler step of the probability-flow ODE from sigma_k to sigma_r. The
student is

    f(x_sigma, sigma) = c_skip(sigma) x_sigma + c_out(sigma) F(c_in(sigma) x_sigma, k)

    c_skip = s_d^2 / ((sigma - sigma_min)^2 + s_d^2),  c_out = (sigma - sigma_min) s_d / sqrt(sigma^2 + s_d^2),
    c_in = 1 / sqrt(sigma^2 + s_d^2)

so f(x, sigma_min) = x (the boundary condition) by construction. F is the FA-RDP Transformer (initialised
from the teacher). Per training example, for adjacent timesteps k > r of an N-interval grid over K..0:

    1. A_k from a demo (Eq. 1)
    2. A_r = one teacher DDIM transition from A_k
    3. loss = || f_theta(A_k, k) - sg[f_theta^-(A_r, r)] ||^2,   theta^- an EMA of theta

Inference: one call f(A_K, K) on the noise prefix, the raw output, no further denoising.
"""
from __future__ import annotations

import copy

import torch
import torch.nn.functional as F

from fardp.data.windows import ACTION_H, WRENCH_H
from fardp.policies.backbone import AppendThenSample, fixed_mode_policy, load_run_model
from fardp.policies.common.transformer import ForceContext, VisualForceTransformer


class ConsistencyModel(AppendThenSample, torch.nn.Module):
    """Student network, frozen teacher and target theta^- (all FA-RDP Transformers). Only the student is
    optimised; the target is part of the state so that a resumed run continues with the same target."""

    @classmethod
    def build(cls, cfg, lowdim_dim: int, n_cameras: int, teacher: VisualForceTransformer | None = None) -> "ConsistencyModel":
        if teacher is None:  # loading a checkpoint: the weights come from its state dict
            teacher = VisualForceTransformer(cfg.model, lowdim_dim=lowdim_dim, n_cameras=n_cameras)
        return cls(teacher, cfg.baselines.consistency)

    def __init__(self, teacher: VisualForceTransformer, ccfg):
        super().__init__()
        self.ccfg, self.cfg = ccfg, teacher.cfg
        self.lowdim_dim, self.n_cameras = teacher.lowdim_dim, teacher.n_cameras
        self.teacher = teacher.eval().requires_grad_(False)
        self.student = copy.deepcopy(teacher).requires_grad_(True)
        if not ccfg.init_from_teacher:
            for m in self.student.modules():
                if hasattr(m, "reset_parameters"):
                    m.reset_parameters()
        self.target = copy.deepcopy(self.student).eval().requires_grad_(False)
        self.schedule = teacher.schedule
        K = self.schedule.K
        self.grid = torch.linspace(K, 0, ccfg.grid_steps + 1).round().long().unique_consecutive()  # (N+1,) descending
        ab = self.schedule.alpha_bar
        self.sigmas = ((1 - ab) / ab).sqrt()  # (K+1,) EDM noise level of each DDPM timestep

    def train(self, mode: bool = True):
        super().train(mode)
        self.teacher.eval()
        self.target.eval()
        return self

    # ----- EDM preconditioning ------------------------------------------------------------------------
    def consistency_fn(self, net: VisualForceTransformer, fctx: ForceContext, a_k: torch.Tensor, k: torch.Tensor) -> torch.Tensor:
        """f(x, sigma_k) in the normalised action space; a_k is the VP-scaled noisy chunk (B, n, Da)."""
        sd, s_min = self.ccfg.sigma_data, self.sigmas[0]
        sigma = self.sigmas[k].view(-1, 1, 1)
        x = a_k * (1 + sigma ** 2).sqrt()  # VE form: A_k / sqrt(ab_k)
        c_skip = sd ** 2 / ((sigma - s_min) ** 2 + sd ** 2)
        c_out = (sigma - s_min) * sd / (sigma ** 2 + sd ** 2).sqrt()
        c_in = 1 / (sigma ** 2 + sd ** 2).sqrt()
        return c_skip * x + c_out * net.denoise(fctx, c_in * x, k, "h")

    def contexts(self, net: VisualForceTransformer, batch: dict) -> ForceContext:
        return net.encode_force(net.encode_slow(batch), batch[WRENCH_H], "h")

    # ----- training -----------------------------------------------------------------------------------
    def compute_loss(self, batch: dict, generator: torch.Generator | None = None) -> tuple[torch.Tensor, dict]:
        s = self.schedule
        A = batch[ACTION_H]  # (B, H, Da)
        B = A.shape[0]
        n = torch.randint(0, len(self.grid) - 1, (B,), generator=generator)
        k, r = self.grid[n], self.grid[n + 1]  # adjacent, k > r
        a_k = s.add_noise(A, torch.randn(A.shape, generator=generator), k)  # 1.
        with torch.no_grad():
            x_t = self.teacher.denoise(self.contexts(self.teacher, batch), a_k, k, "h")
            ab_r = s.alpha_bar[r].view(-1, 1, 1)
            a_r = ab_r.sqrt() * x_t + (1 - ab_r).sqrt() * s.eps_from_x(a_k, x_t, k)  # 2. DDIM k -> r
            y = self.consistency_fn(self.target, self.contexts(self.target, batch), a_r, r)
        pred = self.consistency_fn(self.student, self.contexts(self.student, batch), a_k, k)
        loss = F.mse_loss(pred, y)  # 3.
        return loss, {"loss": loss.item(), "srl": F.mse_loss(pred.detach(), A).item()}

    @torch.no_grad()
    def update_target(self) -> None:
        d = self.ccfg.target_ema
        for pt, ps in zip(self.target.parameters(), self.student.parameters()):
            pt.mul_(d).add_(ps.detach(), alpha=1 - d)

    def optimizer_groups(self, weight_decay: float) -> list[dict]:
        return self.student.optimizer_groups(weight_decay)

    # ----- the runtime's network interface (FARDPPolicy calls these) --------------------------------------
    def encode_slow(self, batch: dict):
        return self.student.encode_slow(batch)

    def extend_force(self, ctx, fctx, wrench_new, mode: str):
        return self.student.extend_force(ctx, fctx, wrench_new, mode)

    @torch.no_grad()
    def sample(self, fctx: ForceContext, a_K: torch.Tensor, mode: str, steps: int = 1) -> torch.Tensor:
        """One call at k = K on the noise prefix: the raw consistency output."""
        k = torch.full((a_K.shape[0],), self.schedule.K, dtype=torch.long)
        return self.consistency_fn(self.student, fctx, a_K, k)


def policy_from_run(run_dir, cfg=None, seed: int = 0):
    model, nz, cfg = load_run_model(run_dir, "consistency", stage="stage3")
    return fixed_mode_policy(model, nz, cfg, "h", seed=seed, steps=1)
