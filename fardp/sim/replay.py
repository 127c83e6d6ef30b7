"""Open-loop policies for the multimodality and reactivity checks: record the targets a policy issued
and play them back blind (no observation is used), or play back their per-timestep mean."""
from __future__ import annotations

import numpy as np

from fardp.interfaces import PolicyStep


class RecordingPolicy:
    """Wraps a policy and keeps every (target, hold) it issues."""

    def __init__(self, policy):
        self.policy = policy
        self.targets: list[np.ndarray] = []
        self.holds: list[float] = []

    def reset(self, seed: int | None = None) -> None:
        self.policy.reset(seed=seed)
        self.targets, self.holds = [], []

    def act(self, obs: dict) -> PolicyStep:
        step = self.policy.act(obs)
        self.targets.append(np.asarray(step.target, dtype=np.float64).copy())
        self.holds.append(float(step.hold))
        return step


class OpenLoopReplay:
    """Issues a fixed target sequence regardless of what it observes; holds the last one afterwards."""

    def __init__(self, targets: np.ndarray, hold: float):
        self.targets = np.asarray(targets, dtype=np.float64)
        self.hold = float(hold)
        self.i = 0

    def reset(self, seed: int | None = None) -> None:
        self.i = 0

    def act(self, obs: dict) -> PolicyStep:
        target = self.targets[min(self.i, len(self.targets) - 1)]
        self.i += 1
        return PolicyStep(target=target.copy(), hold=self.hold)


def mean_trajectory(sequences: list[np.ndarray]) -> np.ndarray:
    """Per-timestep mean of several target sequences (each (N_i, 7)); shorter ones are padded with their
    last target, quaternions are renormalised. This is what a regression policy does to several modes."""
    n = max(len(s) for s in sequences)
    padded = [np.concatenate([s, np.repeat(s[-1:], n - len(s), axis=0)]) for s in sequences]
    mean = np.mean(padded, axis=0)
    mean[:, 3:] /= np.linalg.norm(mean[:, 3:], axis=1, keepdims=True)
    return mean
