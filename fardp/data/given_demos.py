"""Pipeline stage ``demos`` for a dataset that exists already (config ``demos.dataset``: an imported
LeRobot dataset, a real-robot recording): checked episode by episode, then copied whole to
``workdir/demos/demos.zarr``, where the training stages read their demos. The copy keeps a run
reproducible when the source dataset is later appended to or removed."""
from __future__ import annotations

import shutil
from pathlib import Path

from fardp.data.episodes import EpisodeDataset, EpisodeError


def run_stage(spec, workdir, hooks, cfg) -> dict:
    src = Path(cfg.demos.dataset).expanduser()
    source = EpisodeDataset(src)  # raises, naming the path, unless it is a fardp episode dataset
    if len(source) == 0:
        raise EpisodeError(f"demos.dataset {src} holds no complete episodes")
    for i, name in enumerate(source.names):
        hooks.check_cancel()
        source.load(name)  # a truncated or malformed episode fails here, naming it, not in the middle of stage1
        hooks.on_progress(0.5 * (i + 1) / len(source), f"checked {i + 1}/{len(source)} episodes")
    out_dir = Path(workdir) / "demos"
    out_dir.mkdir(parents=True, exist_ok=True)
    final, tmp = out_dir / "demos.zarr", out_dir / "demos.zarr.partial"
    shutil.rmtree(tmp, ignore_errors=True)
    shutil.copytree(src, tmp)
    shutil.rmtree(final, ignore_errors=True)
    tmp.rename(final)  # the dataset appears whole or not at all
    if source.task != spec.task:
        hooks.on_log(f"demos: the dataset's task is {source.task!r}, the job's {spec.task!r}; "
                     "the eval stage runs the job's task in simulation")
    hooks.on_log(f"demos: {len(source)} episodes of {source.task} from {src}")
    return {"episodes": len(source), "task": source.task, "path": str(final), "source": str(src)}
