"""The episode dataset format (zarr): one group per episode, every stream at its own rate.

Layout::

    dataset.zarr/                     attrs: {fardp_format: 1, task: str, ...}
      ep_000000/                      attrs: {seed, lane, success, params..., source}
        wrench/   data (N, 6) f32     t (N,) f64 seconds     attrs: {rate_hz: 30}
        tcp_pose/ data (N, 7) f32     ...                    (x y z qw qx qy qz)
        tcp_target/ data (N, 7) f32   commanded policy-level target (before force compensation)
        rgb_wrist/ data (M, H, W, 3) u8  at 10 Hz
        rgb_third/ data (M, H, W, 3) u8  at 10 Hz
        lowdim/    data (M, D) f32    object poses at 10 Hz (low-dim observation option)

Timestamps of all streams of an episode share one clock (seconds since episode start).
The simulator and the real-robot recorder both write through :class:`EpisodeDatasetWriter`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np
import zarr

FORMAT_VERSION = 1

# Stream names and their per-sample shapes (None = any size on that axis).
STREAM_SHAPES: dict[str, tuple] = {
    "wrench": (6,),
    "tcp_pose": (7,),
    "tcp_target": (7,),
    "rgb_wrist": (None, None, 3),
    "rgb_third": (None, None, 3),
    "lowdim": (None,),
}
REQUIRED_STREAMS = ("wrench", "tcp_pose", "tcp_target")
CAMERA_STREAMS = ("rgb_wrist", "rgb_third")


class EpisodeError(ValueError):
    """An episode is missing, truncated or malformed; the message names the episode."""


def _create_array(group, name: str, data: np.ndarray, chunks=None):
    # zarr 3 has create_array; zarr 2.18 (Python 3.10) has create_dataset.
    if hasattr(group, "create_array"):
        return group.create_array(name, data=data, chunks=chunks or "auto", overwrite=True)
    return group.create_dataset(name, data=data, chunks=chunks or True, overwrite=True)


@dataclass
class Stream:
    t: np.ndarray  # (N,) seconds
    data: np.ndarray  # (N, ...)
    rate_hz: float


@dataclass
class Episode:
    name: str
    attrs: dict
    streams: dict[str, Stream] = field(default_factory=dict)

    def __getitem__(self, key: str) -> Stream:
        if key not in self.streams:
            raise EpisodeError(f"episode {self.name}: has no stream {key!r} (has {sorted(self.streams)})")
        return self.streams[key]

    @property
    def duration(self) -> float:
        return float(min(s.t[-1] for s in self.streams.values()))


def validate_stream(episode: str, name: str, t: np.ndarray, data: np.ndarray) -> None:
    """Raise EpisodeError (naming the episode) unless the stream is well formed."""
    t = np.asarray(t)
    data = np.asarray(data)
    if t.ndim != 1 or len(t) == 0:
        raise EpisodeError(f"episode {episode}: stream {name} is empty or has bad timestamps")
    if len(t) != len(data):
        raise EpisodeError(f"episode {episode}: stream {name} has {len(t)} timestamps but {len(data)} samples (truncated?)")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise EpisodeError(f"episode {episode}: stream {name} timestamps are not strictly increasing")
    shape = STREAM_SHAPES.get(name)
    if shape is not None:
        if data.ndim != 1 + len(shape) or any(s is not None and s != d for s, d in zip(shape, data.shape[1:])):
            raise EpisodeError(f"episode {episode}: stream {name} has sample shape {data.shape[1:]}, expected {shape}")
    if data.dtype.kind == "f" and not np.all(np.isfinite(data)):
        raise EpisodeError(f"episode {episode}: stream {name} contains NaN or inf")


class EpisodeDatasetWriter:
    """Appends episodes to a dataset; each episode is written whole, so a crash leaves no half episode
    registered (an episode counts only once its ``complete`` attribute is set)."""

    def __init__(self, path: str | Path, task: str, **attrs):
        self.path = Path(path)
        self.root = zarr.open_group(str(self.path), mode="a")
        meta = dict(self.root.attrs)
        if meta and meta.get("task") not in (None, task):
            raise EpisodeError(f"dataset {self.path} holds task {meta.get('task')!r}, not {task!r}")
        self.root.attrs.update({"fardp_format": FORMAT_VERSION, "task": task, **attrs})

    def next_name(self) -> str:
        existing = [k for k in self.root.group_keys() if k.startswith("ep_")]
        n = 1 + max((int(k[3:]) for k in existing), default=-1)
        return f"ep_{n:06d}"

    def write_episode(self, streams: dict[str, tuple[np.ndarray, np.ndarray, float]], attrs: dict | None = None,
                      name: str | None = None) -> str:
        """``streams``: name -> (t, data, rate_hz). Returns the episode's group name."""
        name = name or self.next_name()
        for s in REQUIRED_STREAMS:
            if s not in streams:
                raise EpisodeError(f"episode {name}: required stream {s} missing")
        for s, (t, data, _) in streams.items():
            validate_stream(name, s, t, data)
        g = self.root.require_group(name)
        for s, (t, data, rate) in streams.items():
            sg = g.require_group(s)
            data = np.asarray(data)
            chunks = (min(len(data), 64),) + data.shape[1:] if data.ndim > 1 else None
            _create_array(sg, "data", data, chunks=chunks)
            _create_array(sg, "t", np.asarray(t, dtype=np.float64))
            sg.attrs.update({"rate_hz": float(rate)})
        g.attrs.update({**_jsonable(attrs or {}), "complete": True})
        return name


def _jsonable(d: dict) -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, np.generic):
            v = v.item()
        elif isinstance(v, np.ndarray):
            v = v.tolist()
        elif isinstance(v, dict):
            v = _jsonable(v)
        out[k] = v
    return out


class EpisodeDataset:
    """Read side: lists complete episodes and loads them with validation."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not self.path.exists():
            raise EpisodeError(f"dataset {self.path} does not exist")
        self.root = zarr.open_group(str(self.path), mode="r")
        self.attrs = dict(self.root.attrs)
        if self.attrs.get("fardp_format") != FORMAT_VERSION:
            raise EpisodeError(f"dataset {self.path} is not a fardp episode dataset (format {self.attrs.get('fardp_format')})")
        self.names = sorted(k for k in self.root.group_keys() if k.startswith("ep_"))

    @property
    def task(self) -> str:
        return self.attrs.get("task", "")

    def __len__(self) -> int:
        return len(self.names)

    def __iter__(self) -> Iterator[Episode]:
        for n in self.names:
            yield self.load(n)

    def load(self, name: str, streams: tuple[str, ...] | None = None) -> Episode:
        if name not in self.names:
            raise EpisodeError(f"episode {name} is not in {self.path}")
        g = self.root[name]
        attrs = dict(g.attrs)
        if not attrs.get("complete"):
            raise EpisodeError(f"episode {name}: incomplete (the writer did not finish it)")
        ep = Episode(name=name, attrs=attrs)
        present = list(g.group_keys())
        for s in REQUIRED_STREAMS:
            if s not in present:
                raise EpisodeError(f"episode {name}: required stream {s} missing")
        for s in present:
            if streams is not None and s not in streams and s not in REQUIRED_STREAMS:
                continue
            sg = g[s]
            try:
                t = np.asarray(sg["t"][:])
                data = np.asarray(sg["data"][:])
            except Exception as e:  # noqa: BLE001 - a broken chunk surfaces as many exception types
                raise EpisodeError(f"episode {name}: stream {s} cannot be read ({e})") from e
            validate_stream(name, s, t, data)
            ep.streams[s] = Stream(t=t, data=data, rate_hz=float(sg.attrs.get("rate_hz", 0.0)))
        return ep


def dataset_hash(path: str | Path) -> str:
    """sha256 of a dataset's files (relative names and bytes, in sorted order): two tables share demos exactly
    when their hashes match, whichever folder the dataset was read from."""
    import hashlib

    root = Path(path)
    h = hashlib.sha256()
    for f in sorted(p for p in root.rglob("*") if p.is_file()):
        h.update(str(f.relative_to(root)).encode())
        h.update(b"\0")
        h.update(f.read_bytes())
    return h.hexdigest()
