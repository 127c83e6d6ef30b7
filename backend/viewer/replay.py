"""What a replay shows, as plain arrays: built from a trial's stored traces and layout, with no
viser in sight, so that the geometry (and its colours) can be tested on its own.

The end-effector path is a set of line segments whose endpoints take the colour of the frequency
mode selected at that instant: the mode channel is sampled at policy calls, so each path sample
takes the mode of the newest call at or before it (the mode holds until the policy is asked again).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

MODE_COLORS = {0: (42, 111, 219), 1: (232, 121, 30)}  # l: blue, h: orange (the dashboard's legend, sRGB)
NO_MODE_COLOR = (140, 140, 140)  # trials without a mode channel (baselines)


def srgb_to_linear(rgb) -> tuple[int, int, int]:
    """viser hands per-vertex colours to three.js as linear values (a uniform colour is converted, a
    vertex colour is not), so the path would look paler than its legend; send the linear equivalent."""
    c = np.asarray(rgb, dtype=float) / 255.0
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    return tuple(int(round(x)) for x in 255 * lin)


# What the path's vertices carry so that they display as MODE_COLORS.
MODE_VERTEX_COLORS = {m: srgb_to_linear(rgb) for m, rgb in MODE_COLORS.items()}
NO_MODE_VERTEX_COLOR = srgb_to_linear(NO_MODE_COLOR)
PATH_CHANNELS = ("tcp_x", "tcp_y", "tcp_z")
FORCE_CHANNELS = ("fx", "fy", "fz")
MAX_PATH_POINTS = 3000  # a 30 Hz path of 100 s; longer paths are subsampled evenly

# Half-sizes of the shared scene's obstacles (fardp/sim/assets/common.xml), for the static geometry.
OBSTACLE_HALF_SIZES = {"front_block_right": (0.02, 0.02, 0.06), "front_block_left": (0.02, 0.02, 0.06),
                       "center_post": (0.02, 0.015, 0.06)}
DEFAULT_HALF_SIZE = (0.02, 0.02, 0.06)


@dataclass
class Replay:
    trial_id: int
    title: str
    t: np.ndarray  # (N,) path sample times
    path: np.ndarray  # (N, 3) TCP positions
    mode: np.ndarray  # (N,) mode at each path sample: 0 = l, 1 = h, -1 = unknown
    force: np.ndarray  # (N, 3) wrench force at each path sample (zeros if none stored)
    sigma_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    sigma: np.ndarray = field(default_factory=lambda: np.zeros(0))
    layout: dict = field(default_factory=dict)
    tau: float | None = None  # the threshold the trial ran with (the lab's trials.tau), drawn against σ

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0

    def index_at(self, time: float) -> int:
        """The newest path sample at or before ``time``."""
        return int(np.clip(np.searchsorted(self.t, time, side="right") - 1, 0, max(len(self.t) - 1, 0)))


def hold_mode(sample_t: np.ndarray, call_t: np.ndarray, call_mode: np.ndarray) -> np.ndarray:
    """Mode at each sample time: the newest call at or before it; before the first call, the first."""
    if len(call_t) == 0:
        return np.full(len(sample_t), -1, dtype=int)
    idx = np.clip(np.searchsorted(call_t, sample_t, side="right") - 1, 0, len(call_t) - 1)
    return (np.asarray(call_mode)[idx] >= 0.5).astype(int)


def mode_colors(mode: np.ndarray) -> np.ndarray:
    """(N, 3) uint8 vertex colours of the mode values."""
    out = np.empty((len(mode), 3), dtype=np.uint8)
    out[:] = NO_MODE_VERTEX_COLOR
    for value, rgb in MODE_VERTEX_COLORS.items():
        out[mode == value] = rgb
    return out


def path_segments(path: np.ndarray, mode: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Consecutive samples joined: points (N-1, 2, 3) and per-endpoint colours (N-1, 2, 3)."""
    if len(path) < 2:
        return np.zeros((0, 2, 3), np.float32), np.zeros((0, 2, 3), np.uint8)
    points = np.stack([path[:-1], path[1:]], axis=1).astype(np.float32)
    colors = mode_colors(mode)
    return points, np.stack([colors[:-1], colors[1:]], axis=1)


def force_arrows(path: np.ndarray, force: np.ndarray, every: int = 10, metres_per_newton: float = 0.01,
                 min_newtons: float = 0.5) -> np.ndarray:
    """(M, 2, 3) arrows from the TCP along the measured force, every ``every`` samples, skipping
    near-zero forces (before contact they would be noise dots)."""
    idx = np.arange(0, len(path), max(every, 1))
    idx = idx[np.linalg.norm(force[idx], axis=1) >= min_newtons] if len(idx) else idx
    start = path[idx]
    return np.stack([start, start + force[idx] * metres_per_newton], axis=1).astype(np.float32)


def static_boxes(layout: dict) -> list[tuple[str, np.ndarray, tuple[float, float, float]]]:
    """(name, centre, full dimensions) of each obstacle in the trial's layout."""
    boxes = []
    for name, pos in layout.items():
        if name in ("start", "object_pos", "contact"):
            continue
        half = OBSTACLE_HALF_SIZES.get(name, DEFAULT_HALF_SIZE)
        boxes.append((name, np.asarray(pos, dtype=float), tuple(2 * h for h in half)))
    return boxes


def build(trial_id: int, title: str, channels: dict[str, tuple[np.ndarray, np.ndarray]], layout: dict,
          tau: float | None = None) -> Replay:
    """A replay from ``channel -> (t, values)``; the path channels are required."""
    missing = [c for c in PATH_CHANNELS if c not in channels]
    if missing:
        raise ValueError(f"trial {trial_id} has no path to replay (missing channels: {', '.join(missing)})")
    t = channels["tcp_x"][0]
    keep = np.linspace(0, len(t) - 1, min(len(t), MAX_PATH_POINTS)).round().astype(int) if len(t) else np.zeros(0, int)
    t = t[keep]
    path = np.stack([np.interp(t, *channels[c]) for c in PATH_CHANNELS], axis=1)
    if all(c in channels for c in FORCE_CHANNELS):
        force = np.stack([np.interp(t, *channels[c]) for c in FORCE_CHANNELS], axis=1)
    else:
        force = np.zeros_like(path)
    mode = hold_mode(t, *channels["mode"]) if "mode" in channels else np.full(len(t), -1, dtype=int)
    sigma_t, sigma = channels.get("sigma", (np.zeros(0), np.zeros(0)))
    return Replay(trial_id, title, t, path, mode, force, sigma_t, sigma, dict(layout or {}), tau)
