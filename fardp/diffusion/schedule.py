"""DDPM noise schedule (squaredcos_cap_v2), forward noising (paper Eq. 1), the x->eps conversion
(Eq. 2) and deterministic DDIM (eta = 0) for an x-prediction network."""
from __future__ import annotations

import math
from typing import Callable

import torch


def squaredcos_cap_v2_betas(num_steps: int, max_beta: float = 0.999) -> torch.Tensor:
    """Cosine schedule of Nichol & Dhariwal: alpha_bar(t) = cos^2(((t/T)+s)/(1+s) * pi/2), s = 0.008."""

    def alpha_bar(t: float) -> float:
        return math.cos((t + 0.008) / 1.008 * math.pi / 2) ** 2

    betas = [min(1 - alpha_bar((i + 1) / num_steps) / alpha_bar(i / num_steps), max_beta) for i in range(num_steps)]
    return torch.tensor(betas, dtype=torch.float64)


class NoiseSchedule:
    """Holds alpha_bar_k for k = 0..K (K = num_steps - 1 is the initial-noise timestep)."""

    def __init__(self, num_steps: int = 100, min_noise_std: float = 1e-3):
        self.num_steps = num_steps
        self.betas = squaredcos_cap_v2_betas(num_steps)
        self.alpha_bar = torch.cumprod(1 - self.betas, dim=0).float()  # (K+1,)
        # sqrt(1 - alpha_bar) is clamped away from 0 so eps = (A_k - sqrt(ab) A)/sqrt(1 - ab) stays finite at k = 0.
        self.min_noise_std = min_noise_std

    @property
    def K(self) -> int:
        return self.num_steps - 1

    def _coef(self, k: torch.Tensor, like: torch.Tensor):
        ab = self.alpha_bar.to(like.device)[k].view(-1, *([1] * (like.dim() - 1)))
        return ab.sqrt(), (1 - ab).sqrt().clamp_min(self.min_noise_std)

    def add_noise(self, x0: torch.Tensor, eps: torch.Tensor, k: torch.Tensor) -> torch.Tensor:
        """Eq. 1: A_k = sqrt(ab_k) A + sqrt(1 - ab_k) eps."""
        a, s = self._coef(k, x0)
        return a * x0 + s * eps

    def snr(self, k: torch.Tensor) -> torch.Tensor:
        """Signal-to-noise ratio ab_k / (1 - ab_k) per timestep, with the same clamp as ``eps_from_x``."""
        ab = self.alpha_bar.to(k.device)[k]
        return ab / (1 - ab).clamp_min(self.min_noise_std ** 2)

    def eps_from_x(self, x_k: torch.Tensor, x0_hat: torch.Tensor, k: torch.Tensor) -> torch.Tensor:
        """Eq. 2: eps_hat = (A_k - sqrt(ab_k) A_hat) / sqrt(1 - ab_k)."""
        a, s = self._coef(k, x_k)
        return (x_k - a * x0_hat) / s

    def ddim_timesteps(self, num_inference_steps: int) -> list[int]:
        """Descending timesteps from K to 0 (inclusive), evenly spaced."""
        if num_inference_steps < 1:
            raise ValueError("num_inference_steps must be >= 1")
        if num_inference_steps == 1:
            return [self.K]
        ts = torch.linspace(self.K, 0, num_inference_steps).round().long().tolist()
        return list(dict.fromkeys(ts))  # unique, order kept

    def ddim_step(self, x_k: torch.Tensor, x0_hat: torch.Tensor, k: int, k_prev: int | None) -> torch.Tensor:
        """One deterministic DDIM transition A_k -> A_{k_prev} (eta = 0); k_prev None means the clean sample."""
        if k_prev is None:
            return x0_hat
        kt = torch.full((x_k.shape[0],), k, dtype=torch.long)
        eps = self.eps_from_x(x_k, x0_hat, kt)
        ab_prev = self.alpha_bar[k_prev].to(x_k.device)
        return ab_prev.sqrt() * x0_hat + (1 - ab_prev).sqrt() * eps

    def ddim_sample(self, denoise: Callable[[torch.Tensor, int], torch.Tensor], x_K: torch.Tensor,
                    num_inference_steps: int) -> torch.Tensor:
        """Run DDIM from the initial noise ``x_K``; ``denoise(x_k, k) -> x0_hat``. Deterministic in x_K."""
        ts = self.ddim_timesteps(num_inference_steps)
        x = x_K
        for i, k in enumerate(ts):
            x0_hat = denoise(x, k)  # 1. predict the clean chunk on the action manifold
            k_prev = ts[i + 1] if i + 1 < len(ts) else None
            x = self.ddim_step(x, x0_hat, k, k_prev)  # 2. move to the next, less noisy state
        return x
