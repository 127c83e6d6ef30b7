"""Import: a local LeRobot v3.0 dataset into the fardp episode format (zarr).

Which feature is which fardp stream comes from the dataset's own ``meta/fardp.json`` when fardp wrote
it, else from :data:`DEFAULT_KEYS` for the keys present, and ``mapping`` (``{key: field}``) overrides
both. Streams are read at their own rates where the dataset records them (fardp's held 10 Hz streams
keep their own sample times). Otherwise wrench, pose and action come at the dataset's frame rate, and
cameras and low-dim observations at fardp's 10 Hz observation rate (every third frame at 30 fps).
"""
from __future__ import annotations

import io
import shutil
from pathlib import Path
from typing import Callable

import numpy as np

from fardp.data.episodes import CAMERA_STREAMS, REQUIRED_STREAMS, STREAM_SHAPES, EpisodeDatasetWriter
from fardp.data.lerobot.layout import (CODEBASE_VERSION, DATA_DIR, DEFAULT_KEYS, EPISODE_ATTRS_COLUMN,
                                       EPISODE_NAME_COLUMN, EPISODE_T0_COLUMN, EPISODES_DIR, FARDP_META_PATH,
                                       INFO_PATH, RESAMPLING, SAMPLE_T_PREFIX, TASKS_PATH, TIME_TOLERANCE_S,
                                       LeRobotFormatError,
                                       require_extra)
from fardp.data.lerobot.frame_clock import hold_indices
from fardp.data.lerobot.guard import (ImportLimits, check_fps, check_video_template, dataset_file, episode_name,
                                      json_cell, parquet_rows, read_json, video_file)
from fardp.data.lerobot.video import decode_video
from fardp.interfaces import CAMERA_HZ, WRENCH_HZ

LEROBOT_INDEX_FEATURES = ("timestamp", "frame_index", "episode_index", "index", "task_index")
# What each fardp stream must look like in the LeRobot dataset, for the message when it does not.
EXPECTED = {
    "wrench": "a 6-axis force/torque reading (fx fy fz tx ty tz), shape [6]",
    "tcp_pose": "the TCP pose (x y z qw qx qy qz), shape [7]",
    "tcp_target": "the commanded TCP target (x y z qw qx qy qz), shape [7]",
    "lowdim": "a low-dim observation vector, shape [D]",
    "rgb_wrist": "a wrist camera (video or image feature)",
    "rgb_third": "a third-person camera (video or image feature)",
}


def import_lerobot(src: str | Path, out: str | Path, mapping: dict[str, str] | None = None, task: str | None = None,
                   on_episode: Callable[[int, int], None] | None = None, limits: ImportLimits = ImportLimits()) -> dict:
    """Write every episode of the LeRobot dataset in folder ``src`` to the new fardp dataset ``out``. A dataset
    larger than ``limits`` (frames, episodes, uncompressed bytes: read from the parquet footers first) is
    refused before its frames are decoded."""
    require_extra()
    src, out = Path(src), Path(out)
    info = load_info(src)
    fardp_meta = read_json(src, src / FARDP_META_PATH, "fardp metadata") if (src / FARDP_META_PATH).exists() else {}
    fields = resolve_fields(info["features"], _meta_dict(fardp_meta, "fields", src) or None, mapping or {}, src)
    if out.exists():
        raise LeRobotFormatError(f"{out} exists; import writes a new dataset (choose another --out or remove it)")
    episodes = _read_episodes(src, limits)
    tasks = _read_tasks(src, limits)
    data = _read_frames(src, list(fields), limits)
    dataset_attrs = _meta_dict(fardp_meta, "dataset_attrs", src)
    attrs = {k: v for k, v in dataset_attrs.items() if k not in ("fardp_format", "task")}
    if not fardp_meta:
        attrs.update(source="lerobot", lerobot_robot_type=info.get("robot_type"))
    task = task or dataset_attrs.get("task") or next(iter(tasks.values()), "lerobot")
    warnings = []
    if float(info["fps"]) < WRENCH_HZ:
        warnings.append(f"the dataset runs at {info['fps']} fps, below the {WRENCH_HZ:g} Hz of FA-RDP's force and action "
                        "tokens: training windows will repeat its wrench and pose samples")
    tmp = out.with_name(out.name + ".partial")
    shutil.rmtree(tmp, ignore_errors=True)
    rates = _meta_dict(fardp_meta, "rates_hz", src)
    names: set[str] = set()
    try:
        writer = EpisodeDatasetWriter(tmp, task=task, **attrs)
        for i, row in enumerate(episodes):
            if row["episode_index"] not in data:
                raise LeRobotFormatError(f"{src}: episode {row['episode_index']} has no frames in {DATA_DIR}/")
            where = f"{src / EPISODES_DIR}: episode {row['episode_index']}"
            name = episode_name(row.get(EPISODE_NAME_COLUMN), f"{where}, column {EPISODE_NAME_COLUMN}", names)
            streams = _episode_streams(src, info, row, data[row["episode_index"]], fields, rates)
            writer.write_episode(streams, _episode_attrs(row, tasks, where), name=name)
            if on_episode:
                on_episode(i + 1, len(episodes))
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)  # no half dataset left behind
        raise
    tmp.rename(out)  # the dataset appears whole or not at all
    return {"episodes": len(episodes), "task": task, "path": str(out), "fields": fields, "warnings": warnings}


def load_info(src: Path) -> dict:
    path = src / INFO_PATH
    if not path.exists():
        raise LeRobotFormatError(f"{src} is not a local LeRobot dataset (no {INFO_PATH}); import reads local "
                                 "folders only, so download a hub dataset first")
    info = read_json(src, path, "info")
    version = info.get("codebase_version")
    if version != CODEBASE_VERSION:
        raise LeRobotFormatError(f"{src} is a LeRobot dataset of format {version}; this reads {CODEBASE_VERSION} "
                                 "(convert older ones with LeRobot's convert_dataset_v21_to_v30)")
    if not isinstance(info.get("features"), dict) or not all(isinstance(v, dict) for v in info["features"].values()):
        raise LeRobotFormatError(f"{path}: features is not an object of feature objects")
    check_fps(info, path)
    if any(ft.get("dtype") == "video" for ft in info["features"].values()):
        check_video_template(info.get("video_path"), path)
    return info


def _meta_dict(meta: dict, key: str, src: Path) -> dict:
    value = meta.get(key, {})
    if not isinstance(value, dict):
        raise LeRobotFormatError(f"{src / FARDP_META_PATH}: {key} is {type(value).__name__}, not an object")
    return value


def resolve_fields(features: dict, recorded: dict | None, mapping: dict[str, str], src: Path) -> dict[str, str]:
    """{feature key: fardp stream}: the recorded or default names, then the user's mapping over them."""
    fields = dict(recorded) if recorded else {k: f for f, k in DEFAULT_KEYS.items() if k in features}
    for key, field in (recorded or {}).items():
        if key not in features or field not in STREAM_SHAPES:
            raise LeRobotFormatError(f"{src / FARDP_META_PATH}: fields names {key!r} as {field!r}, but the dataset "
                                     f"has no such feature or fardp no such stream")
    for key, field in mapping.items():
        if field not in STREAM_SHAPES:
            raise LeRobotFormatError(f"--map {key}={field}: {field!r} is not a fardp stream "
                                     f"(streams: {', '.join(STREAM_SHAPES)})")
        if key not in features or key in LEROBOT_INDEX_FEATURES:
            own = [k for k in features if k not in LEROBOT_INDEX_FEATURES]
            raise LeRobotFormatError(f"--map {key}={field}: {src} has no feature {key!r} (features: {', '.join(own)})")
        fields = {k: f for k, f in fields.items() if f != field and k != key}
        fields[key] = field
    for key, field in fields.items():
        _check_feature(key, field, features[key])
    for field in REQUIRED_STREAMS:
        if field not in fields.values():
            why = " FA-RDP needs a wrench, and this dataset has none." if field == "wrench" else ""
            own = [k for k in features if k not in LEROBOT_INDEX_FEATURES]
            raise LeRobotFormatError(f"{src}: no feature is the {field} ({EXPECTED[field]}).{why} If one of its "
                                     f"features is, name it with --map KEY={field} (features: {', '.join(own)})")
    return fields


def _check_feature(key: str, field: str, ft: dict) -> None:
    shape = list(ft.get("shape", []))
    if field in CAMERA_STREAMS:
        ok = ft.get("dtype") in ("video", "image") and len(shape) == 3
    elif field == "lowdim":
        ok = len(shape) == 1 and ft.get("dtype", "").startswith("float")
    else:
        ok = shape == list(STREAM_SHAPES[field]) and ft.get("dtype", "").startswith("float")
    if not ok:
        raise LeRobotFormatError(f"feature {key!r} ({ft.get('dtype')}, shape {shape}) cannot be the {field}: "
                                 f"that is {EXPECTED[field]}")


def _parquet_files(src: Path, folder: Path, what: str) -> list[Path]:
    paths = [dataset_file(src, p, what) for p in sorted(folder.glob("*/*.parquet"))]
    if not paths:
        raise LeRobotFormatError(f"{folder} holds no parquet files")
    return paths


def _read_episodes(src: Path, limits: ImportLimits) -> list[dict]:
    import pyarrow.parquet as pq

    paths = _parquet_files(src, src / EPISODES_DIR, "episodes table")
    parquet_rows(paths, None, limits.max_episodes, f"{src / EPISODES_DIR}")
    rows = []
    for p in paths:
        names = pq.ParquetFile(p).schema_arrow.names
        table = pq.read_table(p, columns=[c for c in names if not c.startswith("stats/")])
        rows.extend(table.to_pylist())
    for row in rows:
        if isinstance(row.get("episode_index"), bool) or not isinstance(row.get("episode_index"), int):
            raise LeRobotFormatError(f"{src / EPISODES_DIR}: episode_index {row.get('episode_index')!r} is not an "
                                     "integer")
    return sorted(rows, key=lambda r: r["episode_index"])


def _read_tasks(src: Path, limits: ImportLimits) -> dict[int, str]:
    import pyarrow.parquet as pq

    path = dataset_file(src, src / TASKS_PATH, "tasks table")
    parquet_rows([path], None, limits.max_episodes, str(path))
    table = pq.read_table(path)
    # LeRobot writes the task strings as the pandas index (named or not); a plain "task" column also works.
    name = next((c for c in ("task", "__index_level_0__") if c in table.column_names), None)
    if name is None:
        raise LeRobotFormatError(f"{src / TASKS_PATH} has no task strings (columns {table.column_names})")
    return dict(zip(table.column("task_index").to_pylist(), table.column(name).to_pylist()))


def _read_frames(src: Path, keys: list[str], limits: ImportLimits) -> dict[int, dict[str, np.ndarray]]:
    """episode_index -> {column: (K, ...) values in frame order} of the non-video columns."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    paths = _parquet_files(src, src / DATA_DIR, "frames")
    wanted = ["episode_index", "frame_index", "timestamp", *keys]
    parquet_rows(paths, wanted, limits.max_frames, f"{src / DATA_DIR}", limits.max_data_bytes)
    tables = []
    for p in paths:
        names = pq.ParquetFile(p).schema_arrow.names
        tables.append(pq.read_table(p, columns=[c for c in wanted if c in names]))
    table = pa.concat_tables(tables)
    cols = {c: _column(table.column(c)) for c in table.column_names}
    order = np.lexsort((cols["frame_index"], cols["episode_index"]))
    cols = {c: v[order] for c, v in cols.items()}
    starts = np.flatnonzero(np.r_[True, np.diff(cols["episode_index"]) != 0])
    ends = np.r_[starts[1:], len(order)]
    return {int(cols["episode_index"][a]): {c: v[a:b] for c, v in cols.items()} for a, b in zip(starts, ends)}


def _column(col) -> np.ndarray:
    import pyarrow as pa

    col = col.combine_chunks()
    if pa.types.is_struct(col.type):  # an image feature: encoded bytes per frame, decoded per episode
        return np.array([v["bytes"] for v in col.to_pylist()], dtype=object)
    if pa.types.is_list(col.type) or pa.types.is_fixed_size_list(col.type) or pa.types.is_large_list(col.type):
        return col.flatten().to_numpy(zero_copy_only=False).reshape(len(col), -1)
    return col.to_numpy(zero_copy_only=False)


def _episode_streams(src: Path, info: dict, row: dict, frames: dict, fields: dict[str, str], rates: dict) -> dict:
    """fardp stream -> (t, data, rate_hz) of one episode."""
    fps = float(info["fps"])
    frame_t = _frame_times(row, frames, fps)
    streams = {}
    for key, field in fields.items():
        if info["features"][key]["dtype"] == "video":
            video = video_file(src, info["video_path"], key, row, f"{src / EPISODES_DIR}: episode {row['episode_index']}")
            values = decode_video(video, float(row[f"videos/{key}/from_timestamp"]), len(frame_t), fps)
        else:
            values = frames[key]
        t, idx, rate = _own_rate(key, field, row, frame_t, fps, rates)
        values = values[idx]
        if info["features"][key]["dtype"] == "image":
            values = np.stack([_decode_image(b) for b in values])
        streams[field] = (t, values.astype(np.float32) if values.dtype.kind == "f" else values, rate)
    return streams


def _frame_times(row: dict, frames: dict, fps: float) -> np.ndarray:
    # LeRobot's timestamps are float32 (~1e-6 s off at a few seconds); on the frame grid, as LeRobot's reader
    # requires them to be within its tolerance, frame k is exactly k / fps (plus fardp's t0 when it wrote them).
    on_grid = frames["frame_index"] / fps
    stamped = frames["timestamp"].astype(np.float64)
    frame_t = on_grid if np.all(np.abs(stamped - on_grid) < TIME_TOLERANCE_S) else stamped
    return frame_t + float(row.get(EPISODE_T0_COLUMN) or 0.0)


def _own_rate(key: str, field: str, row: dict, frame_t: np.ndarray, fps: float, rates: dict):
    """(times, frame indices, rate_hz) of a stream at its own rate."""
    sample_t = row.get(SAMPLE_T_PREFIX + key)
    if sample_t is not None:  # held by fardp's export: each sample from the first frame showing it, at its own time
        t = np.asarray(sample_t, dtype=np.float64)
        first = np.searchsorted(frame_t, t - TIME_TOLERANCE_S, side="left")
        return t, np.clip(first, 0, len(frame_t) - 1), float(rates.get(key, CAMERA_HZ))
    if RESAMPLING[field] == "hold" and fps > CAMERA_HZ:
        # fardp's observation steps are frames of the camera (or low-dim) stream at 10 Hz (fardp.data.windows):
        # at the dataset's fps they would be 1/fps apart. Take the frame at or before every 1/10 s.
        n = int(np.floor((frame_t[-1] - frame_t[0]) * CAMERA_HZ + 1e-6)) + 1
        idx = np.unique(hold_indices(frame_t, frame_t[0] + np.arange(n) / CAMERA_HZ))
        return frame_t[idx], idx, CAMERA_HZ
    return frame_t, np.arange(len(frame_t)), float(rates.get(key, fps))


def _decode_image(data: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))


def _episode_attrs(row: dict, tasks: dict[int, str], where: str) -> dict:
    if row.get(EPISODE_ATTRS_COLUMN):
        return json_cell(row[EPISODE_ATTRS_COLUMN], f"{where}, column {EPISODE_ATTRS_COLUMN}")
    attrs = {"source": "lerobot", "lerobot_episode_index": int(row["episode_index"])}
    if row.get("tasks"):
        attrs["task"] = row["tasks"][0]
    for k in ("lane", "success", "seed"):
        if row.get(k) is not None:
            attrs[k] = row[k]
    return attrs
