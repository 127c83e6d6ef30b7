"""Wrench-blind ablation: ImplicitRDP's network and sampler (the FA-RDP backbone at one frequency, k DDIM steps
at every control step) with the wrench input zeroed in training and at run time. Side by side with
``implicit_rdp`` it isolates one thing, the force input: same demos, network, sampler and latency."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal


@dataclass
class WrenchBlindConfig:
    frequency: Literal["h", "l"] = "h"  # as implicit_rdp: trained and run at 30 Hz
    ddim_steps: int = 10  # as implicit_rdp: k DDIM steps at every control step
