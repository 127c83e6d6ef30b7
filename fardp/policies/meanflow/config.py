"""MeanFlow Policy: one-step generation from a learned mean velocity field u(z, r, t) (Geng et al.)."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass
class MeanFlowConfig:
    interval_fraction: float = 0.25  # share of samples with r < t (the rest r = t: plain flow matching)
    time_mean: float = -0.4  # logit-normal time sampler
    time_std: float = 1.0
