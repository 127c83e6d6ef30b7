"""Optimisation settings of the training stages."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from fardp.vocabulary.runtime import DEFAULT_TAU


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


@dataclass
class Stage1Config:
    """Stage 1: training the method's network (diffusion or regression) with the shared loop. Its optimiser
    settings sit under ``optim`` like every stage's (configs before issue 24 had them at ``stage1.*``; the
    experiment config maps those keys)."""

    optim: OptimConfig = field(default_factory=OptimConfig)


@dataclass
class IndicatorConfig:
    """Stage 2: the multimodality indicator head (paper Eq. 5-6)."""

    num_samples: int = 8  # N low-frequency samples per calibration example
    gamma: float = 1.0  # error penalty
    alpha: float = 1.0  # log-sigma regulariser; sigma* = alpha / (gamma * e)
    # "mean": gamma is divided by the calibration split's mean e, so sigma* = alpha * mean_e / (gamma * e) has no
    # units: sigma* = alpha / gamma at the average ambiguity, and tau = 3.5 means "3.5x less ambiguous than
    # average" on every task. "none": Eq. 6 literally; then sigma scales with 1 / e in normalised action units
    # (on the button task sigma came out at ~500 before and ~4,000 in contact, and tau = 3.5 never chose l).
    e_reference: Literal["mean", "none"] = "mean"
    tau: float = DEFAULT_TAU  # mode threshold: sigma > tau -> high-frequency sampler (calibrate per task)
    d_model: int = 64
    n_layers: int = 1
    n_heads: int = 4
    optim: OptimConfig = field(default_factory=lambda: OptimConfig(steps=400, batch_size=64, lr=1e-3, warmup_steps=20,
                                                                   ckpt_every=100000, log_every=20))


@dataclass
class DistillConfig:
    """Stage 3: manifold consistency distillation of the high-frequency sampler (paper Eq. 7)."""

    grid: tuple[int, ...] = (99, 79, 59, 39, 19, 0)  # G, descending; adjacent pairs k > r are distilled
    lambda_mcd: float = 1.0
    lambda_srl: float = 1.0
    target_ema: float = 0.95  # theta_bar, the EMA target network
    optim: OptimConfig = field(default_factory=lambda: OptimConfig(steps=3000, batch_size=64, lr=1e-4, warmup_steps=100,
                                                                   ckpt_every=500))
