"""Diffusion Policy: a 1D-conv UNet over the 10 Hz action chunk, FiLM-conditioned on the slow observation
(proprioception + object poses or camera features, h_o steps) and the diffusion timestep. The wrench is
not an input: this is the vision-only baseline. eps-prediction (as in the original), with the implied
clean chunk clipped to the normalised action range during DDIM sampling."""
from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F

from fardp.data.windows import ACTION_L
from fardp.diffusion import NoiseSchedule
from fardp.nn.encoders import timestep_embedding
from fardp.nn.obs_vector import ObsVectorEncoder
from fardp.nn.unet1d import ConditionalUnet1D


def unet_widths(d_model: int, mult: tuple[float, ...]) -> tuple[int, ...]:
    return tuple(max(8, int(round(d_model * m))) for m in mult)


class EpsDiffusionHead(nn.Module):
    """A conditional UNet denoiser over a (B, T, D) sequence with eps-prediction on the shared schedule."""

    def __init__(self, d_seq: int, d_obs: int, d_model: int, widths, kernel: int, groups: int, diffusion, clip: float):
        super().__init__()
        self.d_model, self.clip = d_model, clip
        self.time_mlp = nn.Sequential(nn.Linear(d_model, d_model), nn.Mish(), nn.Linear(d_model, d_model))
        self.unet = ConditionalUnet1D(d_seq, d_obs + d_model, widths, kernel, groups)
        self.schedule = NoiseSchedule(diffusion.num_train_steps, diffusion.min_noise_std)

    def eps(self, x_k: torch.Tensor, k: torch.Tensor, obs_vec: torch.Tensor) -> torch.Tensor:
        temb = self.time_mlp(timestep_embedding(k, self.d_model))  # (B, d)
        return self.unet(x_k, torch.cat([obs_vec, temb], dim=-1))  # (B, T, D)

    def loss(self, x0: torch.Tensor, obs_vec: torch.Tensor, generator=None) -> torch.Tensor:
        B = x0.shape[0]
        eps = torch.randn(x0.shape, generator=generator)
        k = torch.randint(0, self.schedule.num_steps, (B,), generator=generator)
        return F.mse_loss(self.eps(self.schedule.add_noise(x0, eps, k), k, obs_vec), eps)

    @torch.no_grad()
    def sample(self, obs_vec: torch.Tensor, x_K: torch.Tensor, steps: int) -> torch.Tensor:
        s = self.schedule

        def denoise(x_k, k: int):
            kt = torch.full((x_k.shape[0],), k, dtype=torch.long)
            a, sd = s._coef(kt, x_k)
            return ((x_k - sd * self.eps(x_k, kt, obs_vec)) / a).clamp(-self.clip, self.clip)  # eps -> clean chunk

        return s.ddim_sample(denoise, x_K, steps)


class DPModel(nn.Module):
    @classmethod
    def build(cls, cfg, lowdim_dim: int, n_cameras: int, teacher=None) -> "DPModel":
        return cls(cfg.model, cfg.baselines.dp, lowdim_dim, n_cameras)

    def __init__(self, mcfg, dcfg, lowdim_dim: int = 0, n_cameras: int = 2):
        super().__init__()
        self.cfg, self.dcfg = mcfg, dcfg  # cfg: the shared timing / observation / action settings
        self.lowdim_dim, self.n_cameras = lowdim_dim, n_cameras
        d = mcfg.d_model
        self.obs_encoder = ObsVectorEncoder(mcfg.obs, d, mcfg.timing.obs_steps, lowdim_dim, n_cameras,
                                            mcfg.cnn_widths, mcfg.image_token_grid)
        self.head = EpsDiffusionHead(mcfg.action_dim, self.obs_encoder.out_dim, d, unet_widths(d, dcfg.width_mult),
                                     dcfg.kernel_size, dcfg.n_groups, mcfg.diffusion, dcfg.clip_sample)

    def compute_loss(self, batch: dict, generator: torch.Generator | None = None) -> tuple[torch.Tensor, dict]:
        loss = self.head.loss(batch[ACTION_L], self.obs_encoder(batch), generator)
        return loss, {"loss": loss.item()}

    @torch.no_grad()
    def sample_chunk(self, batch: dict, noise: torch.Tensor) -> torch.Tensor:
        """The 10 Hz chunk (B, H_l, Da) for a slow observation batch, DDIM from ``noise``."""
        return self.head.sample(self.obs_encoder(batch), noise, self.dcfg.ddim_steps)

    def optimizer_groups(self, weight_decay: float) -> list[dict]:
        decay = [p for p in self.parameters() if p.requires_grad and p.dim() >= 2]
        no_decay = [p for p in self.parameters() if p.requires_grad and p.dim() < 2]
        return [{"params": decay, "weight_decay": weight_decay}, {"params": no_decay, "weight_decay": 0.0}]
