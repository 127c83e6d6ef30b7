"""Observation encoders that turn raw streams into tokens of width d_model."""
from __future__ import annotations

import math

import torch
import torch.nn as nn


def group_norm(channels: int) -> nn.GroupNorm:
    # GroupNorm rather than BatchNorm: batch statistics differ between training and batch-1 inference.
    return nn.GroupNorm(min(8, channels), channels)


class ResBlock(nn.Module):
    def __init__(self, c_in: int, c_out: int, stride: int):
        super().__init__()
        self.conv1 = nn.Conv2d(c_in, c_out, 3, stride, 1, bias=False)
        self.norm1 = group_norm(c_out)
        self.conv2 = nn.Conv2d(c_out, c_out, 3, 1, 1, bias=False)
        self.norm2 = group_norm(c_out)
        self.skip = nn.Identity() if (c_in == c_out and stride == 1) else nn.Sequential(
            nn.Conv2d(c_in, c_out, 1, stride, bias=False), group_norm(c_out))

    def forward(self, x):
        h = torch.relu(self.norm1(self.conv1(x)))
        return torch.relu(self.norm2(self.conv2(h)) + self.skip(x))


class ImageEncoder(nn.Module):
    """Small ResNet-style CNN trained from scratch; keeps a g x g feature map as g*g tokens."""

    def __init__(self, widths: tuple[int, ...], d_model: int, token_grid: int):
        super().__init__()
        self.stem = nn.Sequential(nn.Conv2d(3, widths[0], 5, 2, 2, bias=False), group_norm(widths[0]), nn.ReLU())
        stages, c = [], widths[0]
        for w in widths:
            stages.append(ResBlock(c, w, stride=2))
            c = w
        self.stages = nn.Sequential(*stages)
        self.pool = nn.AdaptiveAvgPool2d(token_grid)
        self.proj = nn.Linear(c, d_model)
        self.spatial = nn.Parameter(torch.randn(token_grid * token_grid, d_model) * 0.02)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """(N, 3, H, W) uint8 -> (N, g*g, d)."""
        x = images.float().div(127.5).sub(1.0)
        x = self.pool(self.stages(self.stem(x)))  # (N, c, g, g)
        tokens = x.flatten(2).transpose(1, 2)  # (N, g*g, c)
        return self.proj(tokens) + self.spatial


class MLPToken(nn.Module):
    """A vector observation -> one token."""

    def __init__(self, d_in: int, d_model: int):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(d_in, d_model), nn.GELU(), nn.Linear(d_model, d_model))

    def forward(self, x):
        return self.net(x)


class WrenchGRU(nn.Module):
    """E_fast: a causal GRU over the wrench sequence; token j summarises samples <= j (one per mode)."""

    def __init__(self, hidden: int, d_model: int, warmup: int):
        super().__init__()
        self.warmup = warmup
        self.gru = nn.GRU(6, hidden, batch_first=True)
        self.proj = nn.Linear(hidden, d_model)

    def forward(self, wrench: torch.Tensor, state: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """Without ``state``: (B, warmup + T, 6) -> (B, T, d) tokens (warm-up samples emit none).
        With the ``state`` a previous call returned: (B, T, 6) new samples -> their T tokens. Returns (tokens, state)."""
        if state is not None and wrench.shape[1] == 1:
            # One new sample, as at each control step: the GRU's own cell, a third cheaper at batch 1 than the
            # sequence op and the same arithmetic (a one-step sequence is one cell update).
            g = self.gru
            last = torch.gru_cell(wrench[:, 0], state[0], g.weight_ih_l0, g.weight_hh_l0, g.bias_ih_l0, g.bias_hh_l0)[None]
            h = last.transpose(0, 1)
        else:
            h, last = self.gru(wrench, state)
            if state is None:
                h = h[:, self.warmup:]
        return self.proj(h), last


def timestep_embedding(k: torch.Tensor, dim: int, max_period: float = 10000.0) -> torch.Tensor:
    """Sinusoidal embedding of diffusion timesteps k (B,) -> (B, dim)."""
    half = dim // 2
    freqs = torch.exp(-math.log(max_period) * torch.arange(half, dtype=torch.float32, device=k.device) / half)
    args = k.float()[:, None] * freqs[None]
    return torch.cat([torch.sin(args), torch.cos(args)], dim=-1)


def sinusoidal_table(n: int, dim: int) -> torch.Tensor:
    return timestep_embedding(torch.arange(n), dim)
