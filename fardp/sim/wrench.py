"""F/T sensor model: MuJoCo's force/torque sensors are ideal, a real sensor is late, noisy and drifts.

The model keeps the true (tared, world-frame) wrench at the control rate, and a measurement at time t is
the true wrench at ``t - latency`` plus a bias that random-walks at ``bias_drift`` (N/sqrt(s)) plus white
noise (torque components at a tenth of the force values, in N m).
"""
from __future__ import annotations

from collections import deque

import numpy as np

from fardp.interfaces import WRENCH_NOISE_SCALE


class WrenchSensorModel:
    def __init__(self, noise_std: float, bias_drift: float, latency_s: float, rng: np.random.Generator):
        self.noise_std = float(noise_std)
        self.bias_drift = float(bias_drift)
        self.latency_s = float(latency_s)
        self.rng = rng
        self._scale = WRENCH_NOISE_SCALE
        self._history: deque = deque()
        self.bias = np.zeros(6)
        self._t_last = 0.0
        self.latest = np.zeros(6)

    def reset(self, t: float) -> None:
        self._history.clear()
        self.bias = np.zeros(6)
        self._t_last = float(t)
        self.latest = np.zeros(6)

    def measure(self, t: float, true_wrench: np.ndarray) -> np.ndarray:
        """Record the true wrench at ``t`` and return the measurement the sensor delivers at ``t``."""
        self._history.append((float(t), np.asarray(true_wrench, dtype=np.float64).copy()))
        # keep one sample older than the latency window so there is always something to deliver
        while len(self._history) > 1 and self._history[1][0] <= t - self.latency_s + 1e-9:
            self._history.popleft()
        delayed = self._history[0][1]
        dt = max(t - self._t_last, 0.0)
        self._t_last = float(t)
        self.bias += self.rng.normal(0.0, self.bias_drift * np.sqrt(dt), 6) * self._scale
        self.latest = delayed + self.bias + self.rng.normal(0.0, self.noise_std, 6) * self._scale
        return self.latest
