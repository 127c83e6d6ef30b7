"""Checks on a LeRobot dataset before import reads it: a dataset is a folder someone else wrote, so every
file it names stays inside it and is a regular file, its sizes are read from the parquet footers before any
column is decoded, and every value that becomes a path, a name or a clock is checked first. Each refusal is a
:class:`LeRobotFormatError` that names the file and the field."""
from __future__ import annotations

import json
import math
import re
import stat
from dataclasses import dataclass
from pathlib import Path
from string import Formatter

from fardp.data.lerobot.layout import LeRobotFormatError

MAX_FRAMES = 1_000_000  # frames (data rows) one import reads (9 h at 30 fps): they are held in memory at once
MAX_EPISODES = 100_000  # rows of the episodes table and of the tasks table
MAX_DATA_BYTES = 1024**3  # uncompressed size of the data columns read, from the parquet footers
MAX_FPS = 10_000.0
# An episode becomes a zarr group of that name: one path component of plain characters, so that no name
# can reach outside the dataset or land on another episode's group.
EPISODE_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.\-]{0,99}")
VIDEO_PATH_FIELDS = ("video_key", "chunk_index", "file_index")


@dataclass(frozen=True)
class ImportLimits:
    max_frames: int = MAX_FRAMES
    max_episodes: int = MAX_EPISODES
    max_data_bytes: int = MAX_DATA_BYTES


def dataset_file(src: Path, path: Path, what: str) -> Path:
    """``path`` (inside the dataset ``src``), resolved; refused if it leads outside ``src`` (through ``..`` or a
    symbolic link) or is not a regular file (a device, a FIFO, a folder)."""
    root = src.resolve()
    real = path.resolve()
    if not real.is_relative_to(root):
        raise LeRobotFormatError(f"{what} {path} resolves to {real}, outside the dataset {root}: a dataset may "
                                 "only name files inside its own folder")
    try:
        mode = real.stat().st_mode
    except FileNotFoundError:
        raise LeRobotFormatError(f"{what} {path} is missing") from None
    if not stat.S_ISREG(mode):
        raise LeRobotFormatError(f"{what} {path} is not a regular file")
    return real


def read_json(src: Path, path: Path, what: str) -> dict:
    """A JSON object from a file of the dataset; a clear error naming the file when it is not one."""
    text = dataset_file(src, path, what).read_text(errors="replace")
    return _json_object(text, str(path), lambda e: f"line {e.lineno}, column {e.colno}")


def json_cell(text, where: str) -> dict:
    """A JSON object held in a parquet cell (``where`` names the file, the row and the column)."""
    if not isinstance(text, str):
        raise LeRobotFormatError(f"{where}: expected a JSON string, found {type(text).__name__}")
    return _json_object(text, where, lambda e: f"character {e.pos}")


def _json_object(text: str, where: str, position) -> dict:
    """Parse ``text`` as one JSON object; ``position`` words where a syntax error is (a file has lines, a cell
    has characters)."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as e:
        raise LeRobotFormatError(f"{where}: not valid JSON ({e.msg} at {position(e)})") from None
    if not isinstance(value, dict):
        raise LeRobotFormatError(f"{where}: expected a JSON object, found {type(value).__name__}")
    return value


def check_fps(info: dict, path: Path) -> float:
    fps = info.get("fps")
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not math.isfinite(fps) \
            or not 0 < fps <= MAX_FPS:
        raise LeRobotFormatError(f"{path}: fps {fps!r} is not a frame rate (a number above 0 and at most "
                                 f"{MAX_FPS:g})")
    return float(fps)


def check_video_template(template, path: Path) -> str:
    """``video_path`` may only use LeRobot's own fields, with no attribute or index access."""
    if not isinstance(template, str) or not template:
        raise LeRobotFormatError(f"{path}: video_path {template!r} is not a path template")
    try:
        fields = [f for _, f, _, _ in Formatter().parse(template) if f is not None]
    except ValueError as e:
        raise LeRobotFormatError(f"{path}: video_path {template!r} is not a path template ({e})") from None
    bad = [f for f in fields if f not in VIDEO_PATH_FIELDS]
    if bad:
        raise LeRobotFormatError(f"{path}: video_path {template!r} uses {bad[0]!r}; it may only use "
                                 f"{', '.join('{' + f + '}' for f in VIDEO_PATH_FIELDS)}")
    return template


def video_file(src: Path, template: str, key: str, row: dict, where: str) -> Path:
    """The video of feature ``key`` for an episode row, inside the dataset."""
    indices = {}
    for name in ("chunk_index", "file_index"):
        value = row.get(f"videos/{key}/{name}")
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < 10**9:
            raise LeRobotFormatError(f"{where}: videos/{key}/{name} is {value!r}, not a file index")
        indices[name] = value
    try:
        relative = template.format(video_key=key, **indices)
    except (ValueError, KeyError, IndexError) as e:
        raise LeRobotFormatError(f"{where}: video_path {template!r} cannot be filled in ({e})") from None
    return dataset_file(src, src / relative, f"{where}: video of {key}")


def episode_name(value, where: str, seen: set[str]) -> str | None:
    """The episode's recorded name, if it has one: a plain name, not used by another episode."""
    if value is None:
        return None
    if not isinstance(value, str) or not EPISODE_NAME.fullmatch(value) or set(value) == {"."}:
        raise LeRobotFormatError(f"{where}: episode name {value!r} is not a plain name (letters, digits, _ . -, "
                                 "at most 100, no path)")
    if value in seen:
        raise LeRobotFormatError(f"{where}: episode name {value!r} is used by an earlier episode")
    seen.add(value)
    return value


def parquet_rows(paths: list[Path], columns: list[str] | None, limit: int, what: str,
                 max_bytes: int | None = None) -> int:
    """The rows of ``paths`` from their footers, refused above ``limit`` (and the uncompressed size of
    ``columns`` above ``max_bytes``) before any page is decoded."""
    import pyarrow.parquet as pq

    rows = size = 0
    for p in paths:
        try:
            meta = pq.ParquetFile(p).metadata
        except Exception as e:  # noqa: BLE001 - pyarrow raises several types for a file that is not parquet
            raise LeRobotFormatError(f"{p}: not a readable parquet file ({e})") from None
        rows += meta.num_rows
        if rows > limit:
            raise LeRobotFormatError(f"{what}: {rows:,} rows or more (from the parquet footers, {p} so far), above "
                                     f"the {limit:,} an import reads; raise the limit (--max-frames) if the "
                                     "dataset is meant to be this large")
        if max_bytes is not None:
            size += _columns_bytes(meta, columns)
            if size > max_bytes:
                raise LeRobotFormatError(f"{what}: the columns to read take {size / 2**20:,.0f} MiB or more "
                                         f"uncompressed (from the parquet footers, {p} so far), above the "
                                         f"{max_bytes / 2**20:,.0f} MiB an import reads (--max-data-mb)")
    return rows


def _columns_bytes(meta, columns: list[str] | None) -> int:
    total = 0
    for g in range(meta.num_row_groups):
        group = meta.row_group(g)
        for c in range(group.num_columns):
            chunk = group.column(c)
            top = chunk.path_in_schema
            if columns is None or any(top == k or top.startswith(k + ".") for k in columns):
                total += chunk.total_uncompressed_size
    return total
