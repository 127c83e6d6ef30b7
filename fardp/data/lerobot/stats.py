"""Feature statistics as LeRobot stores them: per episode (episodes table) and over the dataset
(meta/stats.json), each {min, max, mean, std, count, q01, q10, q50, q90, q99}; images per channel in
[0, 1], shaped (3, 1, 1). Quantile normalisation of LeRobot's policies reads the q-values."""
from __future__ import annotations

import numpy as np

QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)  # LeRobot's DEFAULT_QUANTILES


def feature_stats(values: np.ndarray, is_image: bool = False) -> dict[str, np.ndarray]:
    """Statistics of one feature over an episode's frames: (K, D) vectors, (K,) scalars, (K, H, W, 3) images."""
    if is_image:
        x = values.reshape(-1, 3).astype(np.float64) / 255.0
        shape = (3, 1, 1)
    else:
        x = np.asarray(values, dtype=np.float64).reshape(len(values), -1)
        shape = (x.shape[1],)
    out = {"min": x.min(0).reshape(shape), "max": x.max(0).reshape(shape), "mean": x.mean(0).reshape(shape),
           "std": x.std(0).reshape(shape), "count": np.array([len(values)])}
    for q, v in zip(QUANTILES, np.quantile(x, QUANTILES, axis=0)):
        out[f"q{round(q * 100):02d}"] = v.reshape(shape)
    return out


def aggregate(stats: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Stats of the union of episodes (frame-count weighted, variances pooled about the joint mean)."""
    counts = np.array([s["count"][0] for s in stats], dtype=np.float64)
    w = (counts / counts.sum()).reshape((-1,) + (1,) * stats[0]["mean"].ndim)
    means = np.stack([s["mean"] for s in stats])
    mean = (w * means).sum(0)
    var = (w * (np.stack([s["std"] for s in stats]) ** 2 + (means - mean) ** 2)).sum(0)
    out = {"min": np.min([s["min"] for s in stats], axis=0), "max": np.max([s["max"] for s in stats], axis=0),
           "mean": mean, "std": np.sqrt(var), "count": np.array([int(counts.sum())])}
    for key in (k for k in stats[0] if k.startswith("q")):  # LeRobot's approximation: count-weighted mean
        out[key] = (w * np.stack([s[key] for s in stats])).sum(0)
    return out


def to_json(stats: dict[str, dict[str, np.ndarray]]) -> dict:
    return {k: {name: np.asarray(v).tolist() for name, v in s.items()} for k, s in stats.items()}
