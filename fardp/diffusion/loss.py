"""The eps-loss of paper Eq. 3 with an optional per-timestep weight (see ``DiffusionConfig.loss_weighting``)."""
from __future__ import annotations

import torch

from fardp.diffusion.schedule import NoiseSchedule

WEIGHTINGS = ("eps", "min_snr", "x")


def timestep_weights(schedule: NoiseSchedule, k: torch.Tensor, weighting: str, gamma: float = 5.0) -> torch.Tensor:
    """Weight per example on its eps-MSE: 1 for "eps"; min(SNR_k, gamma) / SNR_k for "min_snr"; 1 / SNR_k for
    "x", which turns it into the plain x-error ||A_hat - A||^2 (every timestep weighted alike)."""
    if weighting == "eps":
        return torch.ones(k.shape, dtype=torch.float32, device=k.device)
    if weighting == "min_snr":
        snr = schedule.snr(k)
        return snr.clamp_max(gamma) / snr
    if weighting == "x":
        return 1.0 / schedule.snr(k)
    raise ValueError(f"unknown loss weighting {weighting!r}; expected one of {', '.join(WEIGHTINGS)}")


def weighted_eps_loss(eps_hat: torch.Tensor, eps: torch.Tensor, k: torch.Tensor, schedule: NoiseSchedule,
                      weighting: str = "eps", gamma: float = 5.0) -> torch.Tensor:
    """Mean over the batch of w_k * mean((eps_hat - eps)^2); with "eps" it is the plain MSE of Eq. 3."""
    per_example = (eps_hat - eps).pow(2).flatten(1).mean(1)
    return (timestep_weights(schedule, k, weighting, gamma) * per_example).mean()
