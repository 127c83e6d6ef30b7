"""The multimodality indicator head (paper §IV-B): slow tokens -> logit s, sigma = 1 + exp(s).

High sigma means low action ambiguity (the minimiser of gamma*e*sigma - alpha*log(sigma) is
sigma* = alpha / (gamma * e)), which selects the one-step high-frequency sampler.
"""
from __future__ import annotations

import torch
import torch.nn as nn

from fardp.nn.transformer import Block

# sigma = 1 + exp(s) is capped at 1 + e^20 (~5e8): on near-deterministic calibration data the optimum
# sigma* = alpha / (gamma e) is unbounded, and an overflow to inf would poison traces and thresholds.
MAX_LOGIT = 20.0


class IndicatorHead(nn.Module):
    def __init__(self, d_backbone: int, d_model: int = 64, n_layers: int = 1, n_heads: int = 4):
        super().__init__()
        self.proj = nn.Linear(d_backbone, d_model)
        self.cls = nn.Parameter(torch.zeros(1, 1, d_model))
        self.blocks = nn.ModuleList([Block(d_model, n_heads, 2, 0.0) for _ in range(n_layers)])
        self.ln = nn.LayerNorm(d_model)
        self.out = nn.Linear(d_model, 1)

    def logit(self, slow_tokens: torch.Tensor) -> torch.Tensor:
        """(B, S, d_backbone) -> (B,) logit s."""
        x = torch.cat([self.cls.expand(slow_tokens.shape[0], -1, -1), self.proj(slow_tokens)], dim=1)
        for blk in self.blocks:
            x, _ = blk(x, None, None)
        return self.out(self.ln(x[:, 0])).squeeze(-1)

    def sigma(self, slow_tokens: torch.Tensor) -> torch.Tensor:
        return 1 + torch.exp(self.logit(slow_tokens).clamp(max=MAX_LOGIT))

    def optimizer_groups(self, weight_decay: float) -> list[dict]:
        decay = [p for p in self.parameters() if p.dim() >= 2]
        return [{"params": decay, "weight_decay": weight_decay},
                {"params": [p for p in self.parameters() if p.dim() < 2], "weight_decay": 0.0}]


def indicator_loss(s: torch.Tensor, e: torch.Tensor, gamma: float, alpha: float) -> torch.Tensor:
    """gamma * e * sigma - alpha * log(sigma), with log(sigma) = softplus(s) computed stably."""
    s = s.clamp(max=MAX_LOGIT)
    sigma = 1 + torch.exp(s)
    log_sigma = torch.nn.functional.softplus(s)
    return (gamma * e * sigma - alpha * log_sigma).mean()


def load_indicator(path) -> tuple[IndicatorHead, dict]:
    """(Stage 2 indicator head, checkpoint dict)."""
    from fardp.rundir import load

    ck = load(path)
    head = IndicatorHead(**ck["head_kwargs"])
    head.load_state_dict(ck["head"])
    return head.eval(), ck
