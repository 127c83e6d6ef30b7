"""The noise generator a stochastic policy draws its initial samples from.

A policy is built with its own ``seed``; each trial may pass its own seed to ``reset(seed=...)``. The
generator of a trial then depends on both, so a trial is reproducible on its own, and two trials with
different seeds draw different noise. (Re-seeding with the policy seed alone at every reset, as the first
version did, made every trial of an evaluation draw the same A_K sequence: one lane for all 20 seeds.)
Without a trial seed (the real robot) the generator simply continues from the previous trial.
"""
from __future__ import annotations

import torch

_MIX = 0x9E3779B97F4A7C15  # an odd 64-bit constant (golden ratio): policy seeds and trial seeds do not collide


def trial_generator(policy_seed: int, trial_seed: int | None, current: torch.Generator | None) -> torch.Generator:
    if trial_seed is None:
        return current if current is not None else torch.Generator().manual_seed(int(policy_seed))
    mixed = (int(policy_seed) * _MIX + int(trial_seed) + 1) % (2**63)
    return torch.Generator().manual_seed(mixed)
