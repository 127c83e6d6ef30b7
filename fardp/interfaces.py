"""The small contracts every part of fardp agrees on: observations, policy steps, timing.

Observation dict (what ``env.step``/``env.reset`` and a real ``Robot`` runtime hand a policy),
all arrays numpy, timestamps in seconds on the episode clock:

    "t"            float             time of this observation
    "tcp_pose"     (7,)              newest TCP pose (x y z qw qx qy qz)
    "tcp_pose_hist"(N, 7)            newest N TCP poses at 30 Hz, oldest first (N = HISTORY)
    "wrench"       (N, 6)            newest N wrench samples at 30 Hz (world frame, tared, as the
                                     sensor model delivers them: noise, bias, latency), oldest first
    "wrench_t"     (N,)              their timestamps
    "rgb_wrist"    (Hc, H, W, 3) u8  newest Hc camera frames at 10 Hz, oldest first (if cameras on)
    "rgb_third"    (Hc, H, W, 3) u8
    "image_t"      (Hc,)
    "lowdim"       (Hc, D)           object poses at 10 Hz (low-dim observation option)

A policy returns a :class:`PolicyStep` from ``act(obs)``: the policy-level TCP target and how long
that target stands before the policy is asked again (1/10 s in mode l, 1/30 s in mode h).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

GRID_HZ = 30.0  # the shared temporal grid (paper §IV-D)
CAMERA_HZ = 10.0
WRENCH_HZ = 30.0
COMMAND_HZ = 100.0
HISTORY = 64  # 30 Hz samples of wrench/pose history in an observation (~2.1 s)
CAMERA_HISTORY = 4
# Per-component scale of wrench noise (force N, N, N; torque N m, N m, N m): torques at a tenth of the forces.
# The simulated F/T sensor draws its noise and drift with it, and training-time wrench noise follows it.
WRENCH_NOISE_SCALE = np.array([1.0, 1.0, 1.0, 0.1, 0.1, 0.1])

# Batch keys: what the window sampler (fardp.data) produces and the networks (fardp.nn, fardp.policies) read.
PROPRIO, LOWDIM, IMAGES = "proprio", "lowdim", "images"
WRENCH_H, WRENCH_L = "wrench_h", "wrench_l"
ACTION_H, ACTION_L = "action_h", "action_l"
REF_POSE = "ref_pose"


@dataclass
class PolicyStep:
    target: np.ndarray  # (7,) policy-level TCP pose target (before force compensation)
    hold: float  # seconds until the policy wants to be asked again
    info: dict = field(default_factory=dict)  # e.g. sigma, mode, latency_s


class Policy(Protocol):
    # seed: the trial's seed (the sim rollout passes it) so that a stochastic policy draws noise of its own
    # per trial; None (the real robot) continues the policy's generator.
    def reset(self, seed: int | None = None) -> None: ...

    def act(self, obs: dict) -> PolicyStep: ...


class Cancelled(Exception):
    """Raised inside a stage when its hooks' ``should_cancel()`` turns true (cooperative cancel); the demos,
    training and eval stages raise it and the pipeline's callers catch it."""

    keep_progress = False  # see fardp.pipeline.Stopping
