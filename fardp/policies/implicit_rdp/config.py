"""ImplicitRDP: an end-to-end visual-force diffusion policy at one fixed frequency with consistent
inference (the same A_K prefix denoised with multi-step DDIM at every control step)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal


@dataclass
class ImplicitRDPConfig:
    frequency: Literal["h", "l"] = "h"  # the one frequency it is trained and run at (30 Hz)
    ddim_steps: int = 10  # k DDIM steps at every control step
