"""Export: a fardp episode dataset (zarr, every stream at its own rate) to a local LeRobot v3.0 dataset
(one frame clock). See :mod:`fardp.data.lerobot.layout` for the clock and what happens to each stream."""
from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Callable

import numpy as np

from fardp.data.episodes import FORMAT_VERSION, Episode, EpisodeDataset
from fardp.data.lerobot import frame_clock, stats
from fardp.data.lerobot.layout import (CAMERA_FIELDS, CHUNKS_SIZE, CODEBASE_VERSION, DATA_FILES_SIZE_IN_MB,
                                       DATA_PATH, DEFAULT_KEYS, EPISODE_ATTRS_COLUMN, EPISODE_NAME_COLUMN,
                                       EPISODE_T0_COLUMN, EPISODES_PATH, FARDP_META_PATH, FEATURE_NAMES,
                                       FRAME_HZ, INFO_PATH, RESAMPLING, SAMPLE_T_PREFIX, STATS_PATH, TASKS_PATH,
                                       VIDEO_FILES_SIZE_IN_MB, VIDEO_PATH, LeRobotFormatError, chunk_and_file,
                                       require_extra)
from fardp.data.lerobot.video import encode_video, video_info

INDEX_FEATURES = {  # LeRobot's own per-frame columns
    "timestamp": "float32", "frame_index": "int64", "episode_index": "int64", "index": "int64", "task_index": "int64",
}


def export_lerobot(data: str | Path, out: str | Path, fps: int = FRAME_HZ, robot_type: str | None = None,
                   keys: dict[str, str] | None = None,
                   on_episode: Callable[[int, int], None] | None = None) -> dict:
    """Write every episode of the fardp dataset ``data`` as a LeRobot dataset in the new folder ``out``.
    ``keys`` renames streams (fardp field -> feature key) over :data:`DEFAULT_KEYS`. Returns a summary."""
    require_extra()
    source = EpisodeDataset(data)
    out = Path(out)
    if out.exists() and any(out.iterdir()):
        raise LeRobotFormatError(f"{out} exists and is not empty; a LeRobot dataset is written whole into a new folder")
    if len(source) == 0:
        raise LeRobotFormatError(f"{source.path} holds no episodes")
    tmp = out.with_name(out.name + ".partial")
    shutil.rmtree(tmp, ignore_errors=True)
    builder = _Builder(tmp, fps, {**DEFAULT_KEYS, **(keys or {})}, source.task)
    try:
        for i, name in enumerate(source.names):
            builder.add_episode(source.load(name))
            if on_episode:
                on_episode(i + 1, len(source))
        summary = builder.finish(dict(source.attrs), robot_type)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)  # no half dataset left behind
        raise
    if out.exists():
        out.rmdir()
    tmp.rename(out)  # the dataset appears whole or not at all
    return {**summary, "path": str(out)}


class _Builder:
    def __init__(self, root: Path, fps: int, keys: dict[str, str], task: str):
        self.root, self.fps, self.keys, self.task = root, fps, keys, task
        self.features: dict[str, dict] | None = None  # fixed by the first episode
        self.fields: list[str] = []
        self.tasks: dict[str, int] = {}
        self.tables: list = []  # per-episode frame tables, written in files of <= DATA_FILES_SIZE_IN_MB
        self.rows: list[dict] = []  # episodes table
        self.episode_stats: list[dict] = []
        self.frames = 0
        self.rates: dict[str, float] = {}

    # ---- one episode --------------------------------------------------------------------------
    def add_episode(self, ep: Episode) -> None:
        fields = self._fields_of(ep)
        t0, frame_t = frame_clock.frame_times(
            [ep[f].t for f in fields if RESAMPLING[f] == "interpolate"],
            [(ep[f].t, ep[f].rate_hz or self.fps) for f in fields if RESAMPLING[f] == "hold"], self.fps)
        values = {self.keys[f]: self._resample(ep, f, frame_t) for f in fields}  # key -> (K, ...) on the clock
        self._check_shapes(ep, values)
        e, k = len(self.rows), len(frame_t)
        task = str(ep.attrs.get("task") or self.task)
        values.update(timestamp=(np.arange(k) / self.fps).astype(np.float32), frame_index=np.arange(k),
                      episode_index=np.full(k, e), index=self.frames + np.arange(k),
                      task_index=np.full(k, self.tasks.setdefault(task, len(self.tasks))))
        row = {"episode_index": e, "tasks": [task], "length": k,
               "dataset_from_index": self.frames, "dataset_to_index": self.frames + k}
        ep_stats = {}
        for key in [self.keys[f] for f in fields if f in CAMERA_FIELDS]:  # videos leave the frame table
            frames = values.pop(key)
            row.update(self._write_video(key, e, frames, k))
            ep_stats[key] = stats.feature_stats(frames, is_image=True)
        ep_stats.update({key: stats.feature_stats(v) for key, v in values.items()})
        for f in (f for f in fields if RESAMPLING[f] == "hold"):
            row[SAMPLE_T_PREFIX + self.keys[f]] = ep[f].t[frame_clock.held_samples(ep[f].t, frame_t)[0]].tolist()
        row.update(_episode_metadata(ep, t0))
        row.update({f"stats/{key}/{name}": np.asarray(v).tolist() for key, s in ep_stats.items() for name, v in s.items()})
        self.tables.append(self._frame_table(values))
        self.rows.append(row)
        self.episode_stats.append(ep_stats)
        self.frames += k

    def _fields_of(self, ep: Episode) -> list[str]:
        """The episode's streams; the first episode fixes the dataset's features, the others must match."""
        fields = [f for f in self.keys if f in ep.streams]
        if self.features is None:
            self.fields = fields
            self.features = self._features(ep)
            self.rates = {self.keys[f]: ep[f].rate_hz for f in fields}  # the streams' own rates, for import
        elif fields != self.fields:
            raise LeRobotFormatError(f"episode {ep.name} has streams {fields}, the first episode {self.fields}: "
                                     "a LeRobot dataset has one set of features")
        return fields

    def _check_shapes(self, ep: Episode, values: dict[str, np.ndarray]) -> None:
        for key, v in values.items():
            if list(v.shape[1:]) != list(self.features[key]["shape"]):
                raise LeRobotFormatError(f"episode {ep.name}: {key} has shape {list(v.shape[1:])}, "
                                         f"the first episode {self.features[key]['shape']}")

    def _resample(self, ep: Episode, field: str, frame_t: np.ndarray) -> np.ndarray:
        s = ep[field]
        if RESAMPLING[field] == "hold":
            return s.data[frame_clock.hold_indices(s.t, frame_t)]
        quat = 3 if field in ("tcp_pose", "tcp_target") else None
        return frame_clock.interpolate(s.t, s.data, frame_t, quaternion_at=quat).astype(np.float32)

    def _features(self, ep: Episode) -> dict[str, dict]:
        feats = {}
        for f in self.fields:
            shape = list(ep[f].data.shape[1:])
            if f in CAMERA_FIELDS:
                feats[self.keys[f]] = {"dtype": "video", "shape": shape, "names": ["height", "width", "channels"],
                                       "info": video_info(shape[0], shape[1], self.fps)}
            else:
                feats[self.keys[f]] = {"dtype": "float32", "shape": shape, "names": FEATURE_NAMES.get(f)}
        feats.update({k: {"dtype": d, "shape": [1], "names": None} for k, d in INDEX_FEATURES.items()})
        return feats

    def _write_video(self, key: str, episode: int, frames: np.ndarray, k: int) -> dict:
        # One file per episode and camera: valid v3.0 (each episode row says which file and from when),
        # and an episode never has to be cut out of a longer file again.
        chunk, file = chunk_and_file(episode)
        encode_video(frames, self.root / VIDEO_PATH.format(video_key=key, chunk_index=chunk, file_index=file), self.fps)
        return {f"videos/{key}/chunk_index": chunk, f"videos/{key}/file_index": file,
                f"videos/{key}/from_timestamp": 0.0, f"videos/{key}/to_timestamp": k / self.fps}

    def _frame_table(self, values: dict[str, np.ndarray]):
        import pyarrow as pa

        cols = {}
        for key, v in values.items():
            if v.ndim == 1:
                cols[key] = pa.array(v, type=pa.float32() if INDEX_FEATURES.get(key) == "float32" else pa.int64())
            else:  # LeRobot's Sequence(length=D) is a fixed-size list
                flat = pa.array(np.ascontiguousarray(v, dtype=np.float32).reshape(-1))
                cols[key] = pa.FixedSizeListArray.from_arrays(flat, v.shape[1])
        return pa.table(cols)

    # ---- the whole dataset --------------------------------------------------------------------
    def finish(self, dataset_attrs: dict, robot_type: str | None) -> dict:
        import pyarrow as pa
        import pyarrow.parquet as pq

        data_files = self._write_data_files()
        for row, (chunk, file) in zip(self.rows, data_files):
            row["data/chunk_index"], row["data/file_index"] = chunk, file
            row["meta/episodes/chunk_index"], row["meta/episodes/file_index"] = 0, 0
        episodes = pa.Table.from_pylist(self.rows)
        path = self.root / EPISODES_PATH.format(chunk_index=0, file_index=0)
        path.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(episodes, path)
        _write_tasks(self.root / TASKS_PATH, self.tasks)
        info = {
            "codebase_version": CODEBASE_VERSION, "robot_type": robot_type or f"fardp_{dataset_attrs.get('source', 'sim')}",
            "total_episodes": len(self.rows), "total_frames": self.frames, "total_tasks": len(self.tasks),
            "chunks_size": CHUNKS_SIZE, "data_files_size_in_mb": DATA_FILES_SIZE_IN_MB,
            "video_files_size_in_mb": VIDEO_FILES_SIZE_IN_MB, "fps": self.fps,
            "splits": {"train": f"0:{len(self.rows)}"}, "data_path": DATA_PATH,
            "video_path": VIDEO_PATH if any(f in CAMERA_FIELDS for f in self.fields) else None,
            "features": self.features,
        }
        _write_json(self.root / INFO_PATH, info)
        keys = self.episode_stats[0].keys()
        _write_json(self.root / STATS_PATH, stats.to_json({k: stats.aggregate([s[k] for s in self.episode_stats]) for k in keys}))
        _write_json(self.root / FARDP_META_PATH, {
            "fardp_format": FORMAT_VERSION, "dataset_attrs": dataset_attrs,
            "fields": {self.keys[f]: f for f in self.fields},
            "resampling": {self.keys[f]: RESAMPLING[f] for f in self.fields},
            "rates_hz": self.rates, "frame_hz": self.fps,
        })
        return {"episodes": len(self.rows), "frames": self.frames, "fps": self.fps, "features": list(self.features),
                "codebase_version": CODEBASE_VERSION}

    def _write_data_files(self) -> list[tuple[int, int]]:
        """Frame tables into data/chunk-*/file-*.parquet, a new file once one reaches its size limit;
        returns each episode's (chunk, file)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        where, group, file_no, size = [], [], 0, 0

        def flush():
            chunk, file = chunk_and_file(file_no)
            path = self.root / DATA_PATH.format(chunk_index=chunk, file_index=file)
            path.parent.mkdir(parents=True, exist_ok=True)
            pq.write_table(pa.concat_tables(group), path)

        for table in self.tables:
            if group and size + table.nbytes > DATA_FILES_SIZE_IN_MB * 2**20:
                flush()
                group, file_no, size = [], file_no + 1, 0
            group.append(table)
            size += table.nbytes
            where.append(chunk_and_file(file_no))
        flush()
        return where


def _episode_metadata(ep: Episode, t0: float) -> dict:
    """The episode's lane, success, seed and hidden parameters as columns of their own (what LeRobot's
    tools show), and all its attributes as JSON (what import restores)."""
    attrs = {k: v for k, v in ep.attrs.items() if k != "complete"}
    row = {EPISODE_NAME_COLUMN: ep.name, EPISODE_T0_COLUMN: float(t0),
           "lane": _opt(attrs.get("lane"), str), "success": _opt(attrs.get("success"), bool),
           "seed": _opt(attrs.get("seed"), int), EPISODE_ATTRS_COLUMN: json.dumps(attrs, sort_keys=True)}
    for name, v in (attrs.get("params") or {}).items():
        row[f"params/{name}"] = float(v) if isinstance(v, (int, float)) else json.dumps(v)
    return row


def _opt(v, kind):
    return None if v is None else kind(v)


def _write_tasks(path: Path, tasks: dict[str, int]) -> None:
    """meta/tasks.parquet as LeRobot writes it with pandas: the task string is the (unnamed) index."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    names = sorted(tasks, key=tasks.get)
    table = pa.table({"task_index": pa.array([tasks[t] for t in names], pa.int64()),
                      "__index_level_0__": pa.array(names, pa.string())})
    pandas_meta = {
        "index_columns": ["__index_level_0__"],
        "column_indexes": [{"name": None, "field_name": None, "pandas_type": "unicode", "numpy_type": "object",
                            "metadata": {"encoding": "UTF-8"}}],
        "columns": [{"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64",
                     "metadata": None},
                    {"name": None, "field_name": "__index_level_0__", "pandas_type": "unicode", "numpy_type": "object",
                     "metadata": None}],
        "creator": {"library": "pyarrow", "version": pa.__version__}, "pandas_version": "2.2.3",
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table.replace_schema_metadata({b"pandas": json.dumps(pandas_meta).encode()}), path)


def _write_json(path: Path, obj: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj, indent=4, default=_jsonable))


def _jsonable(v):
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    raise TypeError(f"{type(v).__name__} is not JSON serialisable")
