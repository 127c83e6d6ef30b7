"""Training windows cut from an episode dataset, and the normaliser fitted on them.

One window = one slow tick at observation time t0 (a camera frame). It holds:

    proprio  (h_o, 9)           TCP position + 6D rotation at t0 - (h_o-1-j)/10 s
    lowdim   (h_o, D)           object poses (low-dim observation option)
    images   (h_o, C, 3, H, W)  camera frames (uint8), cameras in DataConfig.cameras order
    wrench_h (W_h + H_h, 6)     30 Hz wrench aligned with the high-frequency chunk (W_h warm-up samples first)
    wrench_l (W_l + H_l, 6)     the same at 10 Hz for the low-frequency chunk
    action_h (H_h, 9)           30 Hz targets relative to the TCP pose at t0 (translation, 6D rotation)
    action_l (H_l, 9)           10 Hz targets, the same times at stride 3
    ref_pose (7,)               the TCP pose at t0 that actions are relative to

Streams are read by timestamp ("latest sample at or before the query time"), so jittered or
out-of-phase streams from a real robot line up the same way as the simulator's.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from fardp.data.episodes import EpisodeDataset, EpisodeError
from fardp.geometry import mat_to_rot6d, quat_to_mat, relative_action
from fardp.interfaces import CAMERA_HZ, GRID_HZ, WRENCH_NOISE_SCALE
# The batch keys live in fardp.interfaces (the networks below this layer read them too); re-exported here.
from fardp.interfaces import ACTION_H, ACTION_L, IMAGES, LOWDIM, PROPRIO, REF_POSE, WRENCH_H, WRENCH_L  # noqa: F401
from fardp.timing import TimingConfig


@dataclass
class DataConfig:
    action_source: Literal["tcp_target", "tcp_pose"] = "tcp_target"
    cameras: tuple[str, ...] = ("rgb_wrist", "rgb_third")
    calib_fraction: float = 0.2  # last episodes held out as the Stage 2 calibration split
    heldout_fraction: float = 0.0  # further episodes held out for validation
    # Training-time Gaussian noise on the normalised low-dim scene input (object and obstacle poses), std in
    # its mean/std units; 0 = none. With 48 training episodes a network can key its path on the exact
    # coordinates of a layout it has seen; the noise makes it read them coarsely. Proprioception is left
    # clean: it is min/max-scaled, where 0.1 is ~2 cm of TCP position.
    obs_noise_std: float = 0.0
    # Share of each training batch drawn from the windows of each episode's first ``start_window_s`` seconds;
    # 0 = uniform over all windows. Demonstrations branch into their lanes only at the episode start: before
    # the tool has moved, the slow observation does not tell the lanes apart, so those few windows (~4% of
    # a button demo) are the only ones whose action distribution is multimodal. Drawn uniformly, a Stage 1
    # run of 6,000 steps sees each of them a few hundred times and samples one blob between the lanes;
    # the rest of the batch stays uniform.
    start_batch_fraction: float = 0.0
    start_window_s: float = 0.3
    # Training-time white noise on the wrench input, std in N (torques a tenth of it, in N m, as the simulated
    # sensor's own noise); 0 = none. In free motion the wrench is nothing but sensor noise, and that noise
    # realisation is a fingerprint of its demo: a network can key a demo's lane on it, and then a new
    # realisation at run time moves its chunk (73 mm median at the end of the first chunk, button task).
    # A fresh draw per batch makes the realisation worthless as a key (10 mm), but at 0.2 N it also cost
    # closed-loop success there (mode l 9/20 -> 2/20), so it is off by default. The two modes' inputs get
    # independent draws.
    wrench_noise_std: float = 0.0
    # Cut each episode's windows at its ``success_t`` attribute (when the task was done; sim demos record it,
    # episodes without it keep all their windows). A demonstration runs on after success: the tool retracts
    # to its standoff point and comes to rest there. That tail puts "stay where you are" and "go back" futures
    # on the very states the approach passes through before it presses (the tool at rest 3 cm short of the
    # button, no force), and an evaluation ends at success, so a policy never needs it.
    end_at_success: bool = False
    # With ``end_at_success``: end each episode where its retract starts instead, and hold every target after
    # that at the target then. ``success_t`` is decided 0.2 s after the tool has let go, and the box's demos
    # retract 0.6 s before that (the box falls back onto the tool as it goes), so the chunks of the windows up
    # to success_t hold the demonstrator's 30 mm retract: 35% of the box's training windows in contact have
    # more than 20 mm of it within the executed second. The box has to be held for 0.5 s, and two frames of
    # observation cannot tell how long it has been held, so the policy can sample the retract early
    # (benchmarks/studies/box_contact_traces.py: it backs off at 0.12-0.16 rad of the 0.26 the box needs).
    # The retract is the motion back along -x (every demonstrator pushes along +x) under way at success_t;
    # it starts at the last target before it that was not moving back faster than ``retract_speed`` m/s (the
    # box's demonstrator holds its target still before it retracts). With this on, no chunk holds a retract.
    # A policy trained so ends its trials at the time limit instead of by letting go (an outcome counts the
    # event).
    end_at_retract: bool = False
    retract_speed: float = 0.002
    # Soft deadband on the wrench input, in N (torques a tenth of it, in N m): w -> sign(w) max(|w| - d, 0)
    # per component, before normalisation, in training and at run time alike (it is stored with the
    # normaliser in every checkpoint). Free-motion readings (sensor noise 0.2 N, drift) become exactly 0, so a
    # network cannot key a demo's lane on its noise realisation; contact forces pass, shifted by d. 0 = off.
    # ``wrench_noise_std`` (and first_chunk_modes.py's fresh-noise probe) add their noise after it, to the
    # normalised input, so combined with a deadband that noise is not banded away.
    wrench_deadband: float = 0.0

    def __post_init__(self):
        if self.obs_noise_std < 0:
            raise ValueError(f"data.obs_noise_std must be >= 0, got {self.obs_noise_std}")
        if not 0 <= self.start_batch_fraction < 1:
            raise ValueError(f"data.start_batch_fraction must be in [0, 1), got {self.start_batch_fraction}")
        if self.start_window_s < 0:
            raise ValueError(f"data.start_window_s must be >= 0, got {self.start_window_s}")
        if self.wrench_noise_std < 0:
            raise ValueError(f"data.wrench_noise_std must be >= 0, got {self.wrench_noise_std}")
        if self.wrench_deadband < 0:
            raise ValueError(f"data.wrench_deadband must be >= 0, got {self.wrench_deadband}")


def pose_to_proprio(pose: np.ndarray) -> np.ndarray:
    """(..., 7) -> (..., 9): position + 6D rotation (the form the network reads)."""
    return np.concatenate([pose[..., :3], mat_to_rot6d(quat_to_mat(pose[..., 3:7]))], axis=-1)


def _index_at(t: np.ndarray, query: np.ndarray) -> np.ndarray:
    """Index of the latest sample at or before each query time (clipped into the stream)."""
    return np.clip(np.searchsorted(t, query + 1e-9, side="right") - 1, 0, len(t) - 1)


class Normalizer:
    """Per-key affine maps fitted on the training split: x_n = (x - shift) / scale.

    Action translation goes to [-1, 1] by dataset limits; the 6D rotation is left as it is (it is
    already bounded and its scale carries meaning). Wrench and low-dim observations: mean/std. The wrench
    map may start with a soft deadband (``stats["wrench"]["deadband"]``, per component, raw units), so every
    user of the normaliser, training batches and each runtime's observation adapter, applies it alike.
    """

    def __init__(self, stats: dict[str, dict[str, np.ndarray]]):
        self.stats = {k: {n: np.asarray(v, dtype=np.float32) for n, v in d.items()} for k, d in stats.items()}

    @staticmethod
    def _minmax(x: np.ndarray, dims: int) -> dict:
        flat = x.reshape(-1, x.shape[-1])
        lo, hi = flat.min(0), flat.max(0)
        shift = np.zeros(x.shape[-1])
        scale = np.ones(x.shape[-1])
        shift[:dims] = (hi[:dims] + lo[:dims]) / 2
        scale[:dims] = np.maximum((hi[:dims] - lo[:dims]) / 2, 1e-4)
        return {"shift": shift, "scale": scale}

    @staticmethod
    def _meanstd(x: np.ndarray) -> dict:
        flat = x.reshape(-1, x.shape[-1])
        return {"shift": flat.mean(0), "scale": np.maximum(flat.std(0), 1e-3)}

    @classmethod
    def fit(cls, arrays: dict[str, np.ndarray], wrench_deadband: float = 0.0) -> "Normalizer":
        """Fitted on raw training arrays; ``wrench_deadband`` (N, torques a tenth) is applied before the
        wrench statistics are taken, as it is before every later normalisation."""
        actions = np.concatenate([arrays[ACTION_H].reshape(-1, 9), arrays[ACTION_L].reshape(-1, 9)])
        stats = {
            "action": cls._minmax(actions, dims=3),
            "proprio": cls._minmax(arrays[PROPRIO], dims=3),
        }
        if wrench_deadband > 0:
            band = (wrench_deadband * WRENCH_NOISE_SCALE).astype(np.float32)
            st = cls._meanstd(soft_deadband(arrays[WRENCH_H], band))
            # a component that never leaves the band in the demos has std ~0: without this floor a reading
            # just past the band at run time would normalise to hundreds. One band width maps to one unit.
            st["scale"] = np.maximum(st["scale"], band)
            stats["wrench"] = {**st, "deadband": band}
        else:
            stats["wrench"] = cls._meanstd(arrays[WRENCH_H])
        if LOWDIM in arrays:
            stats["lowdim"] = cls._meanstd(arrays[LOWDIM])
        return cls(stats)

    def normalize(self, kind: str, x):
        s = self.stats[kind]
        if "deadband" in s:
            x = soft_deadband(x, _like(s["deadband"], x))
        return (x - _like(s["shift"], x)) / _like(s["scale"], x)

    def unnormalize(self, kind: str, x):
        s = self.stats[kind]
        return x * _like(s["scale"], x) + _like(s["shift"], x)

    def state_dict(self) -> dict:
        return {k: {n: v.tolist() for n, v in d.items()} for k, d in self.stats.items()}

    @classmethod
    def from_state_dict(cls, d: dict) -> "Normalizer":
        return cls(d)


def soft_deadband(x, band):
    """sign(x) * max(|x| - band, 0), for numpy arrays and torch tensors (``band`` broadcast per component)."""
    if isinstance(x, np.ndarray):
        return (np.sign(x) * np.maximum(np.abs(x) - band, 0)).astype(x.dtype, copy=False)
    return x.sign() * (x.abs() - band).clamp_min(0)


def _like(a: np.ndarray, x):
    try:
        import torch

        if isinstance(x, torch.Tensor):
            return torch.as_tensor(a, dtype=x.dtype, device=x.device)
    except ImportError:  # pragma: no cover
        pass
    return a


def retract_start(t: np.ndarray, x: np.ndarray, speed: float) -> float:
    """Where the retract under way at the end of a target track (times ``t``, x positions ``x``) began: going
    back from the end, the first target that is not moving back along x faster than ``speed`` (m/s). A track
    that is not retracting at its end keeps its last time (``data.end_at_retract``)."""
    x = np.asarray(x, dtype=np.float64)
    i = len(t) - 1
    while i > 0 and (x[i] - x[i - 1]) / max(t[i] - t[i - 1], 1e-9) < -speed:
        i -= 1
    return float(t[i])


class WindowDataset:
    """All windows of a set of episodes, precomputed as index/value arrays for fast batch gathers."""

    def __init__(self, dataset: EpisodeDataset, episodes: list[str], timing: TimingConfig, data: DataConfig,
                 obs: Literal["lowdim", "images"] = "lowdim"):
        if not episodes:
            raise EpisodeError(f"dataset {dataset.path}: no episodes selected for this split")
        self.timing, self.data, self.obs = timing, data, obs
        self.episodes = episodes
        parts: dict[str, list] = {k: [] for k in (PROPRIO, LOWDIM, WRENCH_H, WRENCH_L, ACTION_H, ACTION_L, REF_POSE)}
        self._frames: list[np.ndarray] = []  # per camera: concatenated frames of all episodes
        image_idx: list[np.ndarray] = []
        frame_offset = 0
        frames_by_cam: dict[str, list[np.ndarray]] = {c: [] for c in data.cameras}
        starts, n_windows, since_start = [], 0, []
        for name in episodes:
            want = (LOWDIM,) if obs == "lowdim" else tuple(data.cameras)
            ep = dataset.load(name, streams=want)
            w = self._episode_windows(ep)
            starts.append(n_windows)
            n_windows += len(w[ACTION_H])
            since_start.append(w["since_start"])
            for k, v in w.items():
                if k in parts:
                    parts[k].append(v)
            if obs == "images":
                for c in data.cameras:
                    frames_by_cam[c].append(ep[c].data)
                image_idx.append(w["image_idx"] + frame_offset)
                frame_offset += len(ep[data.cameras[0]].data)
        self.arrays = {k: np.concatenate(v).astype(np.float32) for k, v in parts.items() if v}
        self.episode_start = np.asarray(starts, dtype=np.int64)  # index of each episode's first window
        since_start = np.concatenate(since_start)  # (N,) s from the episode's first frame to the window's t0
        self.start_windows = np.nonzero(since_start <= data.start_window_s + 1e-6)[0]
        if obs == "images":
            self.frames = np.stack([np.concatenate(frames_by_cam[c]) for c in data.cameras], axis=1)  # (F, C, H, W, 3)
            self.image_idx = np.concatenate(image_idx)  # (N, h_o)
        self.normalizer: Normalizer | None = None

    def __len__(self) -> int:
        return len(self.arrays[ACTION_H])

    def _episode_windows(self, ep) -> dict[str, np.ndarray]:
        tm = self.timing
        ho = tm.obs_steps
        if self.obs == "lowdim":
            clock = ep[LOWDIM]
        else:
            for c in self.data.cameras:
                ep[c]  # raises EpisodeError naming the episode if a camera stream is missing
            clock = ep[self.data.cameras[0]]
        if len(clock.t) < ho:
            raise EpisodeError(f"episode {ep.name}: too short for {ho} observation steps")
        # Anchors are the camera (or low-dim) frames with a full history; observation steps are frames, so a
        # jittered camera clock still gives consecutive frames. Other streams are read at those frames' times.
        frame_idx = np.arange(ho - 1, len(clock.t))[:, None] - (ho - 1 - np.arange(ho))[None]  # (N, h_o)
        success_t = ep.attrs.get("success_t")
        t_end = None  # targets after it are held at its target
        if self.data.end_at_success and success_t is not None:
            t_end = float(success_t)
            if self.data.end_at_retract:
                t_end = self._retract_start(ep, t_end)
            frame_idx = frame_idx[clock.t[frame_idx[:, -1]] <= t_end + 1e-6]
            if len(frame_idx) == 0:
                raise EpisodeError(f"episode {ep.name}: no observation window before its success_t={success_t}")
        obs_times = clock.t[frame_idx]  # (N, h_o)
        t0 = obs_times[:, -1]
        t_start = t0[:, None] - (ho - 1) / CAMERA_HZ  # chunk index 0 of both modes: the first observation step
        pose_s, act_s, wr_s = ep["tcp_pose"], ep[self.data.action_source], ep["wrench"]
        ref = pose_s.data[_index_at(pose_s.t, t0)].astype(np.float64)  # (N, 7)
        proprio = pose_to_proprio(pose_s.data[_index_at(pose_s.t, obs_times)].astype(np.float64))
        out = {"since_start": t0 - clock.t[0], REF_POSE: ref, PROPRIO: proprio}
        for mode, key in (("h", ACTION_H), ("l", ACTION_L)):
            dt = tm.stride(mode) / GRID_HZ
            times = t_start + np.arange(tm.horizon(mode))[None] * dt  # (N, H)
            if t_end is not None and self.data.end_at_retract:
                times = np.minimum(times, t_end)  # no target after the retract starts: that one is held
            targets = act_s.data[_index_at(act_s.t, times)].astype(np.float64)  # held at the last target past the end
            out[key] = np.stack([relative_action(r, tg) for r, tg in zip(ref, targets)])
            warm = tm.force_warmup // tm.stride(mode)
            j = np.arange(-warm, tm.horizon(mode))[None]
            wtimes = t_start + (j - tm.latency(mode)) * dt  # force token j carries the sample l steps earlier
            out[WRENCH_H if mode == "h" else WRENCH_L] = wr_s.data[_index_at(wr_s.t, wtimes)]
        if self.obs == "lowdim":
            out[LOWDIM] = ep[LOWDIM].data[frame_idx]
        else:
            out["image_idx"] = frame_idx
        return out

    def _retract_start(self, ep, success_t: float) -> float:
        a = ep[self.data.action_source]
        done = a.t <= success_t + 1e-6
        if not done.any():
            raise EpisodeError(f"episode {ep.name}: no target before its success_t={success_t}")
        return retract_start(a.t[done], a.data[done, 0], self.data.retract_speed)

    def fit_normalizer(self) -> Normalizer:
        self.normalizer = Normalizer.fit(self.arrays, self.data.wrench_deadband)
        return self.normalizer

    def sample_indices(self, rng: np.random.Generator, batch_size: int) -> np.ndarray:
        """Window indices of one training batch: ``data.start_batch_fraction`` of it from the episodes' start
        windows, the rest uniform over all windows (with the fraction at 0 exactly the uniform draw)."""
        n_start = round(batch_size * self.data.start_batch_fraction)
        idx = rng.integers(0, len(self), batch_size - n_start)
        if n_start == 0:
            return idx
        return np.concatenate([idx, self.start_windows[rng.integers(0, len(self.start_windows), n_start)]])

    def training_batch(self, rng: np.random.Generator, batch_size: int,
                       normalizer: Normalizer | None = None) -> dict[str, np.ndarray]:
        """One augmented training batch (the draw of ``sample_indices``, then scene-input and wrench noise)."""
        nz = normalizer or self.normalizer
        batch = add_obs_noise(self.batch(self.sample_indices(rng, batch_size), nz), self.data.obs_noise_std, rng)
        return add_wrench_noise(batch, self.data.wrench_noise_std, nz, rng)

    def batch(self, idx: np.ndarray, normalizer: Normalizer | None = None) -> dict[str, np.ndarray]:
        """Normalised numpy batch for window indices ``idx``."""
        nz = normalizer or self.normalizer
        if nz is None:
            raise RuntimeError("fit or pass a normalizer first")
        a = self.arrays
        b = {
            ACTION_H: nz.normalize("action", a[ACTION_H][idx]),
            ACTION_L: nz.normalize("action", a[ACTION_L][idx]),
            PROPRIO: nz.normalize("proprio", a[PROPRIO][idx]),
            WRENCH_H: nz.normalize("wrench", a[WRENCH_H][idx]),
            WRENCH_L: nz.normalize("wrench", a[WRENCH_L][idx]),
            REF_POSE: a[REF_POSE][idx],
        }
        if self.obs == "lowdim":
            b[LOWDIM] = nz.normalize("lowdim", a[LOWDIM][idx])
        else:
            b[IMAGES] = self.frames[self.image_idx[idx]].transpose(0, 1, 2, 5, 3, 4)  # (B, h_o, C, 3, H, W)
        return b


def add_obs_noise(batch: dict[str, np.ndarray], std: float, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """The batch with N(0, std^2) added to its normalised low-dim scene input (not to proprio, actions,
    wrench or images); the batch itself is left as it was."""
    if std <= 0 or LOWDIM not in batch:
        return batch
    return {**batch, LOWDIM: batch[LOWDIM] + rng.normal(0.0, std, batch[LOWDIM].shape).astype(batch[LOWDIM].dtype)}


def add_wrench_noise(batch: dict[str, np.ndarray], std: float, normalizer: Normalizer,
                     rng: np.random.Generator) -> dict[str, np.ndarray]:
    """The batch with white noise of ``std`` N (torques ``std``/10 N m) on both normalised wrench inputs, one
    independent draw per sample; the batch itself is left as it was."""
    if std <= 0:
        return batch
    per_dim = (std * WRENCH_NOISE_SCALE / normalizer.stats["wrench"]["scale"]).astype(np.float32)  # in normalised units
    out = dict(batch)
    for key in (WRENCH_H, WRENCH_L):
        out[key] = batch[key] + rng.normal(0.0, 1.0, batch[key].shape).astype(np.float32) * per_dim
    return out


def split_episodes(names: list[str], data: DataConfig) -> dict[str, list[str]]:
    """Deterministic split: the last episodes form the calibration (Stage 2) and held-out splits."""
    n = len(names)
    n_cal = max(1, round(n * data.calib_fraction)) if data.calib_fraction > 0 else 0
    n_held = max(1, round(n * data.heldout_fraction)) if data.heldout_fraction > 0 else 0
    n_train = n - n_cal - n_held
    if n_train < 1:
        raise EpisodeError(f"{n} episodes are too few for calib_fraction={data.calib_fraction}, "
                           f"heldout_fraction={data.heldout_fraction}")
    return {"train": names[:n_train], "calib": names[n_train:n_train + n_cal], "heldout": names[n_train + n_cal:]}


def build_windows(cfg, data_path, split: str = "train") -> WindowDataset:
    """The windows of one split (train / calib / heldout) of an episode dataset, as the experiment config
    ``cfg`` (its ``data`` and ``model`` sections) cuts them."""
    ds = EpisodeDataset(data_path)
    splits = split_episodes(ds.names, cfg.data)
    return WindowDataset(ds, splits[split], cfg.model.timing, cfg.data, obs=cfg.model.obs)


def to_torch(batch: dict, device: str = "cpu") -> dict:
    """A numpy batch as contiguous torch tensors on ``device``."""
    import torch  # the sampler itself is numpy only

    return {k: torch.from_numpy(np.ascontiguousarray(v)).to(device) for k, v in batch.items()}
