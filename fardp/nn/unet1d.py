"""A conditional 1D-conv UNet over a sequence (Diffusion Policy's backbone): residual conv blocks with
GroupNorm and Mish, FiLM (per-channel scale and shift) from a global condition vector, one down/up level
per width, skip connections between matching levels."""
from __future__ import annotations

import torch
import torch.nn as nn


class ConvBlock(nn.Sequential):
    def __init__(self, c_in: int, c_out: int, kernel: int, groups: int):
        super().__init__(nn.Conv1d(c_in, c_out, kernel, padding=kernel // 2), nn.GroupNorm(_groups(c_out, groups), c_out),
                         nn.Mish())


def _groups(channels: int, groups: int) -> int:
    g = min(groups, channels)
    while channels % g:
        g -= 1
    return g


class FiLMResBlock(nn.Module):
    """x (B, C_in, T), cond (B, D) -> (B, C_out, T); the condition scales and shifts the first conv's output."""

    def __init__(self, c_in: int, c_out: int, d_cond: int, kernel: int, groups: int):
        super().__init__()
        self.conv1, self.conv2 = ConvBlock(c_in, c_out, kernel, groups), ConvBlock(c_out, c_out, kernel, groups)
        self.film = nn.Sequential(nn.Mish(), nn.Linear(d_cond, 2 * c_out))
        self.skip = nn.Conv1d(c_in, c_out, 1) if c_in != c_out else nn.Identity()

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        scale, shift = self.film(cond)[:, :, None].chunk(2, dim=1)  # (B, C_out, 1) each
        h = self.conv1(x) * (1 + scale) + shift
        return self.conv2(h) + self.skip(x)


class ConditionalUnet1D(nn.Module):
    """(B, T, D_in) sequence + (B, d_cond) condition -> (B, T, D_in). T must be divisible by 2^(levels-1)."""

    def __init__(self, d_in: int, d_cond: int, widths: tuple[int, ...], kernel: int = 5, groups: int = 8):
        super().__init__()
        self.down, self.up = nn.ModuleList(), nn.ModuleList()
        c = d_in
        for i, w in enumerate(widths):
            last = i == len(widths) - 1
            self.down.append(nn.ModuleList([FiLMResBlock(c, w, d_cond, kernel, groups),
                                            nn.Identity() if last else nn.Conv1d(w, w, 3, 2, 1)]))
            c = w
        self.mid = FiLMResBlock(c, c, d_cond, kernel, groups)
        for w_skip, w_out in zip(reversed(widths[1:]), reversed(widths[:-1])):
            self.up.append(nn.ModuleList([FiLMResBlock(c + w_skip, w_out, d_cond, kernel, groups),
                                          nn.ConvTranspose1d(w_out, w_out, 4, 2, 1)]))
            c = w_out
        self.out = nn.Sequential(ConvBlock(c, c, kernel, groups), nn.Conv1d(c, d_in, 1))

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        h = x.transpose(1, 2)  # (B, D_in, T)
        skips = []
        for block, downsample in self.down:
            h = block(h, cond)
            skips.append(h)
            h = downsample(h)  # (B, w, T / 2^i)
        h = self.mid(h, cond)
        for block, upsample in self.up:  # deepest skip first; the shallowest level is only read by the down path
            h = upsample(block(torch.cat([h, skips.pop()], dim=1), cond))  # (B, w, 2x longer)
        return self.out(h).transpose(1, 2)  # (B, T, D_in)
