"""Diffusion Policy (Chi et al.): a vision-only 1D-conv UNet over the low-frequency action chunk."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass
class DPConfig:
    width_mult: tuple[float, ...] = (0.5, 1.0)  # UNet stage widths as multiples of model.d_model (same budget)
    kernel_size: int = 5
    n_groups: int = 8  # GroupNorm groups in the conv blocks
    ddim_steps: int = 10  # DDIM steps per chunk (once per slow tick, open loop)
    clip_sample: float = 1.0  # the predicted clean chunk is clipped to the normalised action range
