"""Moving multi-rate streams onto one frame clock and back (numpy only).

Frame k of an episode sits at ``t0 + k / fps`` on the episode clock, where ``t0`` is the first time at
which every stream has a sample; the frames end with the shortest interpolated stream.
"""
from __future__ import annotations

import numpy as np

from fardp.data.lerobot.layout import TIME_TOLERANCE_S


def frame_times(interpolated: list[np.ndarray], held: list[tuple[np.ndarray, float]], fps: float) -> tuple[float, np.ndarray]:
    """(t0, (K,) frame times): from the first time every stream has a sample to the end of the shortest
    interpolated stream. A held stream (times, rate) counts as lasting one period past its last sample."""
    t0 = max(float(t[0]) for t in interpolated + [t for t, _ in held])
    t_end = min([float(t[-1]) for t in interpolated] + [float(t[-1]) + 1.0 / rate for t, rate in held])
    if t_end < t0:
        raise ValueError("the streams do not overlap in time")
    n = int(np.floor((t_end - t0) * fps + 1e-6)) + 1
    return t0, t0 + np.arange(n) / fps


def interpolate(t_src: np.ndarray, data: np.ndarray, t: np.ndarray, quaternion_at: int | None = None) -> np.ndarray:
    """Linear interpolation of (N, D) samples at times ``t``. With ``quaternion_at=i``, columns i..i+3 are a
    unit quaternion: interpolated on the hemisphere of the earlier sample and renormalised."""
    data = np.asarray(data, dtype=np.float64)
    if len(t_src) == 1:
        return np.repeat(data[:1], len(t), axis=0)
    j = np.clip(np.searchsorted(t_src, t, side="right") - 1, 0, len(t_src) - 2)  # left neighbour
    w = np.clip((t - t_src[j]) / (t_src[j + 1] - t_src[j]), 0.0, 1.0)[:, None]
    a, b = data[j], data[j + 1].copy()
    if quaternion_at is not None:
        q = slice(quaternion_at, quaternion_at + 4)
        flip = np.sum(a[:, q] * b[:, q], axis=1) < 0  # q and -q are one rotation: take the near one
        b[flip, q] *= -1
    out = (1 - w) * a + w * b
    if quaternion_at is not None:
        out[:, q] /= np.linalg.norm(out[:, q], axis=1, keepdims=True)
    return out


def hold_indices(t_src: np.ndarray, t: np.ndarray, tol: float = TIME_TOLERANCE_S) -> np.ndarray:
    """Index of the newest sample at or before each time (a sample up to ``tol`` late still counts)."""
    return np.clip(np.searchsorted(t_src, t + tol, side="right") - 1, 0, len(t_src) - 1)


def held_samples(sample_t: np.ndarray, frame_t: np.ndarray, tol: float = TIME_TOLERANCE_S) -> tuple[np.ndarray, np.ndarray]:
    """The inverse of :func:`hold_indices`: which samples some frame holds, and the first frame holding
    each. A sample that no frame holds (two within one frame period, or outside the frames) is left out."""
    held = hold_indices(sample_t, frame_t, tol)
    samples, first_frame = np.unique(held, return_index=True)
    return samples, first_frame
