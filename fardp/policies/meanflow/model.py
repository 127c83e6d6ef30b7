"""MeanFlow Policy: the FA-RDP Transformer (mode h, closed loop with force) trained on the mean velocity
field of a linear flow and sampled in one step.

Flow path z_t = (1 - t) x + t eps (t = 1 is noise), instantaneous velocity v = eps - x. The network
predicts the average velocity u(z_t, r, t) over [r, t]; the MeanFlow identity

    u(z_t, r, t) = v - (t - r) d/dt u(z_t, r, t),    d/dt u = v . du/dz + du/dt

gives its regression target, with the total derivative computed by one forward-mode JVP
(``torch.func.jvp`` with tangents (v, 1) for (z, t)). One-step sampling: x = z - u(z, r=0, t=1).
Time conditioning: t on the backbone's timestep embedding (scaled to the diffusion range 0..K), the
interval t - r on a second embedding added to it.
"""
from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F
from torch.func import jvp
from torch.nn.attention import SDPBackend, sdpa_kernel

from fardp.data.windows import ACTION_H, WRENCH_H
from fardp.nn.encoders import timestep_embedding
from fardp.policies.backbone import AppendThenSample, fixed_mode_policy, load_run_model
from fardp.policies.common.transformer import ForceContext, VisualForceTransformer


class MeanFlowModel(AppendThenSample, VisualForceTransformer):
    @classmethod
    def build(cls, cfg, lowdim_dim: int, n_cameras: int, teacher=None) -> "MeanFlowModel":
        model = cls(cfg.model, lowdim_dim=lowdim_dim, n_cameras=n_cameras)
        model.mf = cfg.baselines.meanflow
        return model

    def __init__(self, cfg, lowdim_dim: int = 0, n_cameras: int = 2):
        super().__init__(cfg, lowdim_dim, n_cameras)
        d = cfg.d_model
        self.interval_mlp = nn.Sequential(nn.Linear(d, d), nn.GELU(), nn.Linear(d, d))
        self.mf = None

    def velocity(self, fctx: ForceContext, z: torch.Tensor, r: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        """Average velocity u(z, r, t) (B, n, Da) for times r <= t in [0, 1] (B,)."""
        scale = float(self.schedule.K)
        interval = self.interval_mlp(timestep_embedding((t - r) * scale, self.cfg.d_model))  # (B, d)
        return self.denoise(fctx, z, t * scale, "h", cond=interval)

    def sample_times(self, B: int, generator) -> tuple[torch.Tensor, torch.Tensor]:
        """(r, t): two logit-normal times, sorted; for a share 1 - interval_fraction r = t (flow matching)."""
        n = torch.randn(B, 2, generator=generator) * self.mf.time_std + self.mf.time_mean
        s = torch.sigmoid(n).sort(dim=1).values  # (B, 2), r <= t
        r, t = s[:, 0], s[:, 1]
        same = torch.rand(B, generator=generator) >= self.mf.interval_fraction
        return torch.where(same, t, r), t

    def compute_loss(self, batch: dict, generator: torch.Generator | None = None) -> tuple[torch.Tensor, dict]:
        x = batch[ACTION_H]  # (B, H, Da)
        B = x.shape[0]
        fctx = self.encode_force(self.encode_slow(batch), batch[WRENCH_H], "h")
        # 1. a point on the flow path and its instantaneous velocity
        eps = torch.randn(x.shape, generator=generator)
        r, t = self.sample_times(B, generator)
        tb = t.view(B, 1, 1)
        z = (1 - tb) * x + tb * eps  # (B, H, Da)
        v = eps - x
        # 2. u and its total time derivative along the path in one forward-mode pass (the math attention
        #    kernel: the fused CPU kernels have no forward-mode derivative)
        with sdpa_kernel(SDPBackend.MATH):
            u, dudt = jvp(lambda z_, t_: self.velocity(fctx, z_, r, t_), (z, t), (v, torch.ones_like(t)))
        # 3. the MeanFlow target, with a stop-gradient
        target = (v - (tb - r.view(B, 1, 1)) * dudt).detach()
        loss = F.mse_loss(u, target)
        return loss, {"loss": loss.item()}

    @torch.no_grad()
    def sample(self, fctx: ForceContext, a_K: torch.Tensor, mode: str, steps: int = 1) -> torch.Tensor:
        """One step from the noise prefix a_K (B, n, Da): x = z - u(z, 0, 1)."""
        B = a_K.shape[0]
        return a_K - self.velocity(fctx, a_K, torch.zeros(B), torch.ones(B))


def policy_from_run(run_dir, cfg=None, seed: int = 0):
    model, nz, cfg = load_run_model(run_dir, "meanflow")
    return fixed_mode_policy(model, nz, cfg, "h", seed=seed, steps=1)
