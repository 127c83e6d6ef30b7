"""The 100 Hz command layer every method shares (paper §IV implementation details), in sim and on the robot.

Policies emit TCP targets at 10 or 30 Hz. Between two policy targets this layer interpolates linearly
(translation; rotation by normalised quaternion interpolation), and each 100 Hz command is corrected
with the latest measured world-frame external force::

    p_cmd = p_policy - lambda * f_ext        (translation only, lambda = 1e-4 m/N)

``f_ext`` is the tared force the tool applies to the world (pushing into a wall along +x gives
f_ext.x > 0), so the correction backs the command off and a press at controller stiffness k settles at
F / (1 + k*lambda). It is a small pure class with no simulator dependency: the caller supplies the clock.
"""
from __future__ import annotations

import numpy as np

DEFAULT_LAMBDA = 1e-4


def _nlerp(q0: np.ndarray, q1: np.ndarray, a: float) -> np.ndarray:
    if np.dot(q0, q1) < 0:  # take the short way round
        q1 = -q1
    q = (1 - a) * q0 + a * q1
    return q / np.linalg.norm(q)


class CommandLayer:
    def __init__(self, force_comp_lambda: float = DEFAULT_LAMBDA, rate_hz: float = 100.0):
        self.force_comp_lambda = float(force_comp_lambda)
        self.rate_hz = float(rate_hz)
        self._start = np.zeros(7)
        self._goal = np.zeros(7)
        self._t_set = 0.0
        self._hold = 0.0

    def reset(self, t: float, pose: np.ndarray) -> None:
        """Start at rest at ``pose`` (x y z qw qx qy qz)."""
        pose = np.asarray(pose, dtype=np.float64).copy()
        self._start, self._goal, self._t_set, self._hold = pose, pose.copy(), float(t), 0.0

    def set_target(self, t: float, target: np.ndarray, hold: float) -> None:
        """A new policy target at time ``t``, to be reached ``hold`` seconds later. Interpolation starts
        from where the previous interpolation is now, so a target that arrives early causes no jump."""
        target = np.asarray(target, dtype=np.float64)
        if target.shape != (7,) or not np.all(np.isfinite(target)):
            raise ValueError(f"policy target must be a finite (7,) pose, got shape {target.shape}")
        self._start = self.policy_target(t)
        self._goal = target.copy()
        self._goal[3:] /= np.linalg.norm(self._goal[3:])
        self._t_set, self._hold = float(t), max(float(hold), 0.0)

    def policy_target(self, t: float) -> np.ndarray:
        """The interpolated policy-level target at time ``t`` (before force compensation)."""
        a = 1.0 if self._hold <= 0 else float(np.clip((t - self._t_set) / self._hold, 0.0, 1.0))
        out = np.empty(7)
        out[:3] = (1 - a) * self._start[:3] + a * self._goal[:3]
        out[3:] = _nlerp(self._start[3:], self._goal[3:], a)
        return out

    def command(self, t: float, f_ext: np.ndarray | None) -> np.ndarray:
        """The pose sent to the impedance controller at time ``t`` given the newest measured force."""
        cmd = self.policy_target(t)
        if f_ext is not None:
            cmd[:3] -= self.force_comp_lambda * np.asarray(f_ext, dtype=np.float64)[:3]
        return cmd
