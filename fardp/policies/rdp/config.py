"""Reactive Diffusion Policy (Xue et al.): slow latent diffusion over an asymmetric tokenizer's latent,
fast decoder that turns the latent and the newest wrench into 30 Hz actions."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass
class RDPConfig:
    latent_steps: int = 12  # the 48-step 30 Hz chunk is compressed 4x in time
    latent_dim: int = 4  # channels per latent step
    width_mult: tuple[float, ...] = (0.5, 1.0)  # slow UNet stage widths as multiples of model.d_model
    decoder_hidden: int = 64  # GRU width of the fast decoder
    kernel_size: int = 5
    n_groups: int = 8
    ddim_steps: int = 10  # DDIM steps for the latent, once per slow tick
    recon_weight: float = 1.0  # tokenizer reconstruction loss
    diffusion_weight: float = 1.0  # latent diffusion loss (on the stop-gradient latent)
