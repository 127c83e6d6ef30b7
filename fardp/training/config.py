"""Optimisation settings of the training stages."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass
class OptimConfig:
    steps: int = 20000
    batch_size: int = 64
    lr: float = 3e-4
    weight_decay: float = 1e-3
    warmup_steps: int = 500  # linear warm-up, then cosine decay to 0
    ema_decay: float = 0.999
    grad_clip: float = 1.0
    seed: int = 0
    ckpt_every: int = 1000  # steps between (atomic) checkpoints; the last step always saves
    log_every: int = 25  # steps between metrics callbacks
    threads: int = 2  # torch intra-op threads on CPU
    device: str = "cpu"
