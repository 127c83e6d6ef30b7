"""A synthetic two-mode dataset in the episode format, for tests and quick experiments.

The TCP rests at one pose while the commanded target is held at an offset of +y or -y (a fair coin
per episode, e.g. pressing against a wall on either side); nothing in the observation tells the two
apart, so every window's action chunk has exactly two modes. A policy that averages modes returns
y = 0; a diffusion policy should return both offsets. The wrench is noise plus a push that starts
at a random time, so force-dependent behaviour can be tested too.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from fardp.data.episodes import EpisodeDatasetWriter


def write_two_mode_dataset(path: str | Path, episodes: int = 16, seconds: float = 2.5, seed: int = 0,
                           task: str = "synthetic_two_mode", image_size: int = 0, offset: float = 0.05) -> Path:
    rng = np.random.default_rng(seed)
    w = EpisodeDatasetWriter(path, task=task)
    t30 = np.arange(int(seconds * 30)) / 30.0
    t10 = np.arange(int(seconds * 10)) / 10.0
    for e in range(episodes):
        sign = 1.0 if e % 2 == 0 else -1.0
        pos = np.tile([0.0, 0.0, 0.2], (len(t30), 1)) + rng.normal(0, 1e-4, (len(t30), 3))
        pose = np.concatenate([pos, np.tile([1.0, 0, 0, 0], (len(t30), 1))], axis=1).astype(np.float32)
        target = pose.copy()
        target[:, 1] += sign * offset
        wrench = rng.normal(0, 0.1, (len(t30), 6)).astype(np.float32)
        t_push = rng.uniform(0.5, 2.0)
        wrench[t30 >= t_push, 2] += 5.0
        lowdim = np.tile([0.3, -0.1, 0.05, 0.0], (len(t10), 1)).astype(np.float32)
        lowdim += rng.normal(0, 1e-3, lowdim.shape).astype(np.float32)
        streams = {"wrench": (t30, wrench, 30.0), "tcp_pose": (t30, pose, 30.0), "tcp_target": (t30, target, 30.0),
                   "lowdim": (t10, lowdim, 10.0)}
        if image_size:
            img = np.zeros((len(t10), image_size, image_size, 3), np.uint8)
            img[..., 0] = (np.arange(len(t10)) * 8 % 255)[:, None, None]
            streams["rgb_wrist"] = (t10, img, 10.0)
            streams["rgb_third"] = (t10, img[..., ::-1].copy(), 10.0)
        w.write_episode(streams, {"seed": int(e), "mode": int(sign), "source": "sim"})
    return Path(path)
