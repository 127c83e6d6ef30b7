"""Pre-LN Transformer blocks whose attention can take cached keys/values of earlier token groups.

FA-RDP runs one masked sequence [slow | force | action] but computes it group by group: slow tokens
attend only to slow tokens, force tokens to slow + earlier force, action tokens to slow + force +
earlier actions. Each group's per-layer keys/values therefore depend only on the groups before it,
so they are cached (slow once per chunk, force once per control step) and reused by later groups.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn as nn
import torch.nn.functional as F


@dataclass
class KV:
    k: torch.Tensor  # (B, heads, T, head_dim)
    v: torch.Tensor

    def cat(self, other: "KV") -> "KV":
        return KV(torch.cat([self.k, other.k], dim=2), torch.cat([self.v, other.v], dim=2))

    def repeat_batch(self, n: int) -> "KV":
        return KV(self.k.repeat_interleave(n, 0), self.v.repeat_interleave(n, 0))


class Block(nn.Module):
    def __init__(self, d_model: int, n_heads: int, ffn_mult: int, dropout: float):
        super().__init__()
        self.n_heads = n_heads
        self.ln1 = nn.LayerNorm(d_model)
        self.qkv = nn.Linear(d_model, 3 * d_model)
        self.proj = nn.Linear(d_model, d_model)
        self.ln2 = nn.LayerNorm(d_model)
        self.mlp = nn.Sequential(nn.Linear(d_model, ffn_mult * d_model), nn.GELU(), nn.Linear(ffn_mult * d_model, d_model))
        self.drop = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor, prefix: KV | None, mask: torch.Tensor | None) -> tuple[torch.Tensor, KV]:
        """x (B, T, d); prefix: cached K/V of earlier groups; mask (T, T_prefix + T) bool, True = may attend."""
        B, T, D = x.shape
        q, k, v = self.qkv(self.ln1(x)).split(D, dim=-1)
        q, k, v = (t.view(B, T, self.n_heads, D // self.n_heads).transpose(1, 2) for t in (q, k, v))  # (B, h, T, hd)
        own = KV(k, v)
        full = prefix.cat(own) if prefix is not None else own
        att = F.scaled_dot_product_attention(q, full.k, full.v, attn_mask=mask)  # (B, h, T, hd)
        x = x + self.drop(self.proj(att.transpose(1, 2).reshape(B, T, D)))
        x = x + self.drop(self.mlp(self.ln2(x)))
        return x, own
