"""Reactive Diffusion Policy: an asymmetric tokenizer and a slow latent diffusion policy.

    encoder   30 Hz action chunk (B, 48, 9) -> compact latent (B, L, Dz), strided 1D convs, tanh-bounded
    decoder   latent + wrench sequence -> 30 Hz actions; a causal GRU over the wrench samples, started
              from the latent and fed the latent step at each sample, so action p reacts to wrench <= p
    slow      a conv-UNet eps-diffusion over the latent, conditioned on the slow observation only

One training run optimises the tokenizer's reconstruction and the latent diffusion on the stop-gradient
latent together (RDP trains them one after the other; sharing the shared loop's single stage keeps one
run per method)."""
from __future__ import annotations

import math

import torch
import torch.nn as nn
import torch.nn.functional as F

from fardp.data.windows import ACTION_H, WRENCH_H
from fardp.nn.obs_vector import ObsVectorEncoder
from fardp.policies.dp.model import EpsDiffusionHead, unet_widths


class ActionEncoder(nn.Module):
    """(B, H, Da) -> (B, L, Dz), H / L a power of two."""

    def __init__(self, action_dim: int, horizon: int, latent_steps: int, latent_dim: int, width: int):
        super().__init__()
        factor = horizon // latent_steps
        if horizon % latent_steps or factor & (factor - 1):
            raise ValueError(f"horizon {horizon} / latent_steps {latent_steps} must be a power of two")
        layers = [nn.Conv1d(action_dim, width, 5, padding=2), nn.Mish()]
        for _ in range(int(math.log2(factor))):
            layers += [nn.Conv1d(width, width, 4, 2, 1), nn.Mish()]
        layers.append(nn.Conv1d(width, latent_dim, 1))
        self.net = nn.Sequential(*layers)

    def forward(self, action: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.net(action.transpose(1, 2))).transpose(1, 2)  # (B, L, Dz) in (-1, 1)


class FastDecoder(nn.Module):
    """latent (B, L, Dz) + wrench (B, W + n, 6) (W warm-up samples first) -> actions (B, n, Da), causal in the wrench."""

    def __init__(self, latent_steps: int, latent_dim: int, horizon: int, hidden: int, action_dim: int, warmup: int):
        super().__init__()
        self.factor, self.warmup = horizon // latent_steps, warmup
        self.init = nn.Sequential(nn.Linear(latent_steps * latent_dim, hidden), nn.Tanh())
        self.gru = nn.GRU(6 + latent_dim, hidden, batch_first=True)
        self.out = nn.Sequential(nn.Linear(hidden + latent_dim, hidden), nn.Mish(), nn.Linear(hidden, action_dim))

    def forward(self, latent: torch.Tensor, wrench: torch.Tensor) -> torch.Tensor:
        n = wrench.shape[1] - self.warmup
        z_t = latent.repeat_interleave(self.factor, dim=1)[:, :n]  # (B, n, Dz): latent step of each action
        z_w = torch.cat([z_t[:, :1].expand(-1, self.warmup, -1), z_t], dim=1)  # warm-up samples see the first step
        h0 = self.init(latent.flatten(1))[None]  # (1, B, hidden)
        h, _ = self.gru(torch.cat([wrench, z_w], dim=-1), h0)  # (B, W + n, hidden)
        return self.out(torch.cat([h[:, self.warmup:], z_t], dim=-1))  # (B, n, Da)


class RDPModel(nn.Module):
    @classmethod
    def build(cls, cfg, lowdim_dim: int, n_cameras: int, teacher=None) -> "RDPModel":
        return cls(cfg.model, cfg.baselines.rdp, lowdim_dim, n_cameras)

    def __init__(self, mcfg, rcfg, lowdim_dim: int = 0, n_cameras: int = 2):
        super().__init__()
        self.cfg, self.rcfg = mcfg, rcfg
        self.lowdim_dim, self.n_cameras = lowdim_dim, n_cameras
        tm, d = mcfg.timing, mcfg.d_model
        self.encoder = ActionEncoder(mcfg.action_dim, tm.horizon_h, rcfg.latent_steps, rcfg.latent_dim, d)
        self.decoder = FastDecoder(rcfg.latent_steps, rcfg.latent_dim, tm.horizon_h, rcfg.decoder_hidden,
                                   mcfg.action_dim, tm.force_warmup)
        self.obs_encoder = ObsVectorEncoder(mcfg.obs, d, tm.obs_steps, lowdim_dim, n_cameras, mcfg.cnn_widths,
                                            mcfg.image_token_grid)
        self.slow = EpsDiffusionHead(rcfg.latent_dim, self.obs_encoder.out_dim, d, unet_widths(d, rcfg.width_mult),
                                     rcfg.kernel_size, rcfg.n_groups, mcfg.diffusion, clip=1.0)

    def compute_loss(self, batch: dict, generator: torch.Generator | None = None) -> tuple[torch.Tensor, dict]:
        action = batch[ACTION_H]  # (B, 48, Da)
        latent = self.encoder(action)  # (B, L, Dz)
        recon = F.mse_loss(self.decoder(latent, batch[WRENCH_H]), action)
        diffusion = self.slow.loss(latent.detach(), self.obs_encoder(batch), generator)
        loss = self.rcfg.recon_weight * recon + self.rcfg.diffusion_weight * diffusion
        return loss, {"loss": loss.item(), "recon": recon.item(), "latent_diffusion": diffusion.item()}

    @torch.no_grad()
    def sample_latent(self, batch: dict, noise: torch.Tensor) -> torch.Tensor:
        """Slow policy: the latent (B, L, Dz) for a slow observation, DDIM from ``noise``."""
        return self.slow.sample(self.obs_encoder(batch), noise, self.rcfg.ddim_steps)

    @torch.no_grad()
    def decode(self, latent: torch.Tensor, wrench: torch.Tensor) -> torch.Tensor:
        """Fast policy: actions (B, n, Da) for the wrench samples so far (B, W + n, 6)."""
        return self.decoder(latent, wrench)

    def optimizer_groups(self, weight_decay: float) -> list[dict]:
        decay = [p for p in self.parameters() if p.requires_grad and p.dim() >= 2]
        no_decay = [p for p in self.parameters() if p.requires_grad and p.dim() < 2]
        return [{"params": decay, "weight_decay": weight_decay}, {"params": no_decay, "weight_decay": 0.0}]
