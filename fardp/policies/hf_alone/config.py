"""High-frequency alone: the Stage 1 FA-RDP model run in mode h with no distillation (paper Table III)."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass
class HFAloneConfig:
    h_steps: int = 1  # one undistilled call at k = K per control step
