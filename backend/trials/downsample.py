"""Min/max-preserving downsampling: each bucket keeps its smallest and largest sample in time
order, so spikes (a contact impulse) survive at any zoom level, unlike striding or averaging."""
from __future__ import annotations

import numpy as np


def minmax_indices(values: np.ndarray, points: int) -> np.ndarray:
    """Indices (sorted) of at most ``points`` samples that keep every bucket's min and max."""
    n = len(values)
    if n <= points:
        return np.arange(n)
    buckets = max(points // 2, 1)
    edges = np.linspace(0, n, buckets + 1).astype(np.int64)
    # Pad to equal-size buckets so that argmin/argmax run vectorised over a 2-D view.
    width = int(np.max(np.diff(edges)))
    idx = edges[:-1, None] + np.arange(width)[None, :]
    valid = idx < edges[1:, None]
    idx = np.minimum(idx, n - 1)
    v = values[idx]
    lo = np.where(valid, v, np.inf).argmin(axis=1)
    hi = np.where(valid, v, -np.inf).argmax(axis=1)
    rows = np.arange(buckets)
    keep = np.concatenate([idx[rows, lo], idx[rows, hi]])
    return np.unique(keep)[:points]
