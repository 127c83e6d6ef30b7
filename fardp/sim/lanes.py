"""Which pre-contact lane an executed trajectory took, read off the path itself (never from a script).

The lane is decided where the TCP crosses the obstacle row: by its y relative to the three obstacles
(right block < centre post < left block in y; "right" is -y as seen from the robot looking along +x).
"""
from __future__ import annotations

import numpy as np

from fardp.records import LANES
from fardp.sim.tasks.base import OBSTACLES


def crossing_y(xy: np.ndarray, row_x: float) -> float | None:
    """y of the path where x first reaches ``row_x`` (linear between samples), None if it never does."""
    xy = np.asarray(xy, dtype=np.float64)
    idx = np.nonzero(xy[:, 0] >= row_x)[0]
    if len(idx) == 0:
        return None
    i = int(idx[0])
    if i == 0:
        return float(xy[0, 1])
    (x0, y0), (x1, y1) = xy[i - 1], xy[i]
    a = (row_x - x0) / (x1 - x0) if x1 != x0 else 1.0
    return float(y0 + a * (y1 - y0))


def classify_lane(xy: np.ndarray, obstacles: dict[str, np.ndarray]) -> str | None:
    """Lane name (one of LANES) of a TCP path ``xy`` (N, 2) through obstacles at their initial positions."""
    row_x = float(np.mean([obstacles[n][0] for n in OBSTACLES]))
    y = crossing_y(xy, row_x)
    if y is None:
        return None
    yr, yp, yl = (float(obstacles[n][1]) for n in OBSTACLES)
    if y < yr:
        return LANES[0]  # right
    if y < yp:
        return LANES[1]  # middle_right
    if y < yl:
        return LANES[2]  # middle_left
    return LANES[3]  # left
