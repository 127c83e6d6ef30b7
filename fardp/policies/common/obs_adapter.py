"""Turns a runtime observation dict (``fardp.interfaces``) into the network's normalised inputs, the same
way the window sampler cuts training windows: observation steps are the newest camera frames, other
streams are read at those frames' times, and force token j carries the wrench sample measured
``latency_steps`` mode-steps before its grid time."""
from __future__ import annotations

import numpy as np
import torch

from fardp.data.windows import IMAGES, LOWDIM, PROPRIO, Normalizer, _index_at, pose_to_proprio
from fardp.interfaces import CAMERA_HZ, GRID_HZ
from fardp.policies.common.config import FARDPConfig


class ObsAdapter:
    def __init__(self, cfg: FARDPConfig, normalizer: Normalizer, cameras: tuple[str, ...]):
        self.cfg, self.nz, self.cameras = cfg, normalizer, cameras

    def slow_batch(self, obs: dict) -> tuple[dict, float, np.ndarray]:
        """(batch of one, t0 = time of the newest frame, reference TCP pose at t0)."""
        ho = self.cfg.timing.obs_steps
        frame_t = np.asarray(obs["image_t"])[-ho:]
        t0 = float(frame_t[-1])
        pose_t = np.asarray(obs["wrench_t"])  # pose history is sampled on the same 30 Hz grid as the wrench
        poses = np.asarray(obs["tcp_pose_hist"])
        ref = poses[_index_at(pose_t, np.array([t0]))[0]].astype(np.float64)
        proprio = pose_to_proprio(poses[_index_at(pose_t, frame_t)].astype(np.float64))
        b = {PROPRIO: self.nz.normalize("proprio", proprio.astype(np.float32))[None]}
        if self.cfg.obs == "lowdim":
            b[LOWDIM] = self.nz.normalize("lowdim", np.asarray(obs["lowdim"], np.float32)[-ho:])[None]
        else:
            imgs = np.stack([np.asarray(obs[c])[-ho:] for c in self.cameras], axis=1)  # (h_o, C, H, W, 3)
            b[IMAGES] = imgs.transpose(0, 1, 4, 2, 3)[None]
        return {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in b.items()}, t0, ref

    def chunk_start(self, t0: float) -> float:
        return t0 - (self.cfg.timing.obs_steps - 1) / CAMERA_HZ

    def wrench(self, obs: dict, t_start: float, mode: str, n: int, start: int = 0) -> torch.Tensor:
        """Normalised wrench samples of force tokens start..n-1 of a chunk, (1, n - start, 6); from token 0
        the warm-up samples come first, (1, warmup + n, 6)."""
        tm = self.cfg.timing
        dt = tm.stride(mode) / GRID_HZ
        first = -(tm.force_warmup // tm.stride(mode)) if start == 0 else start
        times = t_start + (np.arange(first, n) - tm.latency(mode)) * dt
        w = np.asarray(obs["wrench"], np.float32)[_index_at(np.asarray(obs["wrench_t"]), times)]
        return torch.from_numpy(self.nz.normalize("wrench", w))[None]
