"""Regression Policy w/ Force: the FA-RDP backbone trained with an MSE objective on 30 Hz chunks."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal


@dataclass
class RegressionConfig:
    frequency: Literal["h", "l"] = "h"  # chunk rate it predicts (closed loop with force, like the backbone)
