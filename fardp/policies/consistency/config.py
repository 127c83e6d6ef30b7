"""Consistency Policy (Prasad et al.): consistency distillation of the Stage 1 teacher with EDM
preconditioning; one network call from the raw output at inference."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass
class ConsistencyConfig:
    sigma_data: float = 0.5  # EDM's data scale in c_skip / c_out / c_in
    grid_steps: int = 20  # N intervals of the teacher's ODE over the DDPM timesteps K..0
    target_ema: float = 0.95  # theta^- (the consistency target network)
    init_from_teacher: bool = True
