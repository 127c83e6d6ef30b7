"""Which server folders a job may read: the config keys that name a path (``demos.dataset``,
``eval.latency_profile``) must resolve, symlinks and ``..`` included, to an existing path under the lab's own
data folder (``FARDP_DATA_DIR``, and the artifact store where the lab's jobs write their datasets) or a folder an
admin lists in ``FARDP_DATASET_DIRS`` (``os.pathsep``-separated). Anything else is a 422 at submit naming the key
and the setting, the same answer whether or not the path exists, so the API cannot be asked which files the
server holds."""
from __future__ import annotations

import os
from pathlib import Path

from backend.errors import AppError
from fardp.eval.latency import DEFAULT_PROFILE

# dotted config key -> what it names ("dir" or "file"); "" keeps the default
PATH_KEYS = {"demos.dataset": "dir", "eval.latency_profile": "file"}
# defaults a job may also name explicitly (what "" stands for)
BUILT_IN = {"eval.latency_profile": (DEFAULT_PROFILE,)}


def allowed_dirs(settings) -> list[Path]:
    extra = [Path(d).expanduser().resolve() for d in (settings.dataset_dirs or "").split(os.pathsep) if d.strip()]
    return [settings.resolved_data_dir, settings.resolved_artifact_root, *extra]


def _lookup(config: dict, dotted: str):
    node = config
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def _inside(path: Path, dirs: list[Path]) -> bool:
    return any(path == d or path.is_relative_to(d) for d in dirs)


def check_paths(config: dict, overrides: list[str], settings) -> None:
    """A 422 naming the key and FARDP_DATASET_DIRS for the first path-valued key of the resolved ``config``
    that leaves the allowed folders, does not exist or is not of its kind."""
    dirs = allowed_dirs(settings)
    for key, kind in PATH_KEYS.items():
        value = _lookup(config, key)
        if not isinstance(value, str) or not value.strip():
            continue
        try:
            path = Path(value).expanduser().resolve()
        except (OSError, RuntimeError, ValueError):
            path = None
        ok = path is not None and (_inside(path, dirs) or path in BUILT_IN.get(key, ()))
        if ok:
            ok = path.is_dir() if kind == "dir" else path.is_file()
        if not ok:
            what = "an existing folder" if kind == "dir" else "an existing file"
            raise AppError(f"overrides: {key} must name {what} under the lab's data folder or a folder an admin "
                           f"lists in FARDP_DATASET_DIRS (allowed now: {', '.join(map(str, dirs))}); "
                           f"{value[:200]!r} is not one", 422, "overrides",
                           extra={"errors": [{"override": _index(overrides, key), "key": key,
                                              "msg": f"{key} is outside FARDP_DATASET_DIRS or missing"}]})


def _index(overrides: list[str], key: str) -> int | None:
    """The last override that sets ``key`` (the one that counts), if an override set it."""
    hits = [i for i, text in enumerate(overrides) if text.split("=", 1)[0].strip() == key]
    return hits[-1] if hits else None
