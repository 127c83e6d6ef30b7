"""Closed-loop evaluation settings (section ``eval`` of an experiment config)."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass
class EvalConfig:
    trials: int = 20
    seed_start: int = 10_000  # evaluation seeds are disjoint from the demonstration seeds (0, 1, ...)
    latency_s: float | None = None  # None: pay the measured wall-clock latency; a number: a fixed latency model
    mode_policy: str = "adaptive"  # adaptive | l | h (h with a Stage 3 student = "high-frequency distilled alone")
