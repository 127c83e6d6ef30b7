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


def write_two_condition_dataset(path: str | Path, episodes: int = 24, seconds: float = 2.5, seed: int = 0,
                                offset: float = 0.05) -> Path:
    """Two conditions told apart by the low-dim observation: condition +1 is two-mode (target at +y or -y),
    condition -1 is one-mode (always +y). The multimodality indicator should be lower on the first."""
    rng = np.random.default_rng(seed)
    w = EpisodeDatasetWriter(path, task="synthetic_two_condition")
    t30 = np.arange(int(seconds * 30)) / 30.0
    t10 = np.arange(int(seconds * 10)) / 10.0
    for e in range(episodes):
        multimodal = e % 2 == 0
        sign = (1.0 if (e // 2) % 2 == 0 else -1.0) if multimodal else 1.0
        pos = np.tile([0.0, 0.0, 0.2], (len(t30), 1)) + rng.normal(0, 1e-4, (len(t30), 3))
        pose = np.concatenate([pos, np.tile([1.0, 0, 0, 0], (len(t30), 1))], axis=1).astype(np.float32)
        target = pose.copy()
        target[:, 1] += sign * offset
        wrench = rng.normal(0, 0.1, (len(t30), 6)).astype(np.float32)
        lowdim = np.tile([1.0 if multimodal else -1.0, 0.0, 0.0], (len(t10), 1)).astype(np.float32)
        lowdim += rng.normal(0, 1e-3, lowdim.shape).astype(np.float32)
        w.write_episode({"wrench": (t30, wrench, 30.0), "tcp_pose": (t30, pose, 30.0), "tcp_target": (t30, target, 30.0),
                         "lowdim": (t10, lowdim, 10.0)}, {"seed": int(e), "multimodal": multimodal, "source": "sim"})
    return Path(path)


class SyntheticObsStream:
    """Runtime observation dicts (``fardp.interfaces``) on a clock: 30 Hz wrench/pose history, 10 Hz frames
    of low-dim object poses (and optional images). For runtime tests and latency benchmarks."""

    def __init__(self, seed: int = 0, lowdim_dim: int = 3, image_size: int = 0, cameras=("rgb_wrist", "rgb_third")):
        from fardp.interfaces import CAMERA_HISTORY, HISTORY

        self.rng = np.random.default_rng(seed)
        self.samples: list[tuple[float, np.ndarray, np.ndarray]] = []
        self.lowdim_dim, self.image_size, self.cameras = lowdim_dim, image_size, cameras
        self.history, self.camera_history = HISTORY, CAMERA_HISTORY

    def obs(self, t: float) -> dict:
        while not self.samples or self.samples[-1][0] + 1 / 30 <= t + 1e-9:
            ts = 0.0 if not self.samples else self.samples[-1][0] + 1 / 30
            pose = np.array([0.01 * ts, 0.0, 0.2, 1, 0, 0, 0])
            self.samples.append((ts, self.rng.normal(size=6), pose))
        del self.samples[:-self.history]
        s = [self.samples[0]] * (self.history - len(self.samples)) + self.samples
        frames = np.maximum(np.floor(t * 10 + 1e-9) / 10 - np.arange(self.camera_history)[::-1] / 10, 0.0)
        obs = {"t": t, "tcp_pose": s[-1][2], "tcp_pose_hist": np.array([x[2] for x in s]),
               "wrench": np.array([x[1] for x in s]), "wrench_t": np.array([x[0] for x in s]), "image_t": frames,
               "lowdim": np.tile(np.linspace(0.1, 0.3, self.lowdim_dim), (len(frames), 1)) + frames[:, None]}
        if self.image_size:
            for c in self.cameras:
                obs[c] = self.rng.integers(0, 255, (len(frames), self.image_size, self.image_size, 3), dtype=np.uint8)
        return obs
