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

    def head(self, n: int) -> "KV":
        """The first n tokens (views, no copy)."""
        return KV(self.k[:, :, :n], self.v[:, :, :n])

    def repeat_batch(self, n: int) -> "KV":
        return KV(self.k.repeat_interleave(n, 0), self.v.repeat_interleave(n, 0))


def additive_mask(mask: torch.Tensor | None) -> torch.Tensor | None:
    """A boolean attention mask (True = may attend) as the additive float mask (0 / -inf) SDPA adds to the
    scores. The same arithmetic as passing the boolean mask (SDPA converts it so itself), but the CPU kernel
    takes the float mask about twice as fast, so callers that reuse a mask convert it once."""
    if mask is None or mask.dtype != torch.bool:
        return mask
    return torch.zeros(mask.shape).masked_fill_(~mask, float("-inf"))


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

    def forward(self, x: torch.Tensor, prefix: KV | None, mask: torch.Tensor | None,
                keep_prefix: bool = False, last: int | None = None) -> tuple[torch.Tensor, KV]:
        """x (B, T, d); prefix: cached K/V of earlier groups; mask (T, T_prefix + T), bool (True = may attend)
        or additive float. Returns (x, own K/V), or with ``keep_prefix`` (x, prefix + own K/V), which the
        attention builds anyway, so a caller that extends a cache need not concatenate again.

        ``last``: only the last ``last`` tokens' outputs are wanted (the network's last block, when the caller
        reads only the newest action): keys and values are still computed for all T tokens, the attention,
        projection and MLP only for those rows. Returns x (B, last, d).

        The layers are called through torch.nn.functional with the modules' own parameters: at batch 1 the
        per-module call overhead is a tenth of a control step (the arithmetic is the same)."""
        B, T, D = x.shape
        ln1, ln2, up, down = self.ln1, self.ln2, self.mlp[0], self.mlp[2]
        h = F.layer_norm(x, ln1.normalized_shape, ln1.weight, ln1.bias, ln1.eps)
        q, k, v = F.linear(h, self.qkv.weight, self.qkv.bias).view(B, T, 3, self.n_heads, D // self.n_heads) \
            .permute(2, 0, 3, 1, 4).unbind(0)  # each (B, h, T, hd)
        own = KV(k, v)
        full = prefix.cat(own) if prefix is not None else own
        if last is not None:
            x, q, T = x[:, -last:], q[:, :, -last:], last
            mask = None if mask is None else mask[-last:]
        att = F.scaled_dot_product_attention(q, full.k, full.v, attn_mask=mask)  # (B, h, T, hd)
        att = F.linear(att.transpose(1, 2).reshape(B, T, D), self.proj.weight, self.proj.bias)
        x = x + (self.drop(att) if self.training else att)
        h = F.layer_norm(x, ln2.normalized_shape, ln2.weight, ln2.bias, ln2.eps)
        h = F.linear(F.gelu(F.linear(h, up.weight, up.bias), approximate=self.mlp[1].approximate), down.weight, down.bias)
        x = x + (self.drop(h) if self.training else h)
        return x, (full if keep_prefix else own)
