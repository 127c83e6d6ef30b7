"""Pipeline stage ``demos`` for a dataset that exists already (config ``demos.dataset``: an imported
LeRobot dataset, a real-robot recording): copied whole to ``workdir/demos/demos.zarr``, where the training
stages read their demos, then checked episode by episode. The copy keeps a run reproducible when the source
dataset is later appended to or removed.

A dataset holding a symbolic link is refused, and the copy keeps any link as a link (never the file it points
to): a link to a file outside the dataset would otherwise put that file's bytes into the run folder, and from
there into the run's tarball. Episodes are read from the copy, after it is checked, so a link made in the source
between the check and the copy is never followed either."""
from __future__ import annotations

import os
import shutil
from pathlib import Path

from fardp.data.episodes import EpisodeDataset, EpisodeError


def first_symlink(root: Path) -> Path | None:
    """The first symbolic link under ``root`` (or ``root`` itself), without following any."""
    if root.is_symlink():
        return root
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        for name in sorted(dirnames + filenames):
            path = Path(dirpath) / name
            if path.is_symlink():
                return path
    return None


def run_stage(spec, workdir, hooks, cfg) -> dict:
    src = Path(cfg.demos.dataset).expanduser()
    if not src.is_dir():
        raise EpisodeError(f"demos.dataset {src} does not exist")
    link = first_symlink(src)
    if link is not None:
        raise EpisodeError(f"demos.dataset {src} holds a symbolic link ({link.relative_to(src.parent)}); "
                           "datasets are copied without following links, so copy the data in instead")
    out_dir = Path(workdir) / "demos"
    out_dir.mkdir(parents=True, exist_ok=True)
    final, tmp = out_dir / "demos.zarr", out_dir / "demos.zarr.partial"
    shutil.rmtree(tmp, ignore_errors=True)
    shutil.copytree(src, tmp, symlinks=True)  # a link made since the check is copied as a link ...
    if first_symlink(tmp) is not None:  # ... and refused here, before anything reads the copy
        shutil.rmtree(tmp, ignore_errors=True)
        raise EpisodeError(f"demos.dataset {src} gained a symbolic link while it was copied; refused")
    try:
        source = EpisodeDataset(tmp)  # raises unless it is a fardp episode dataset
        if len(source) == 0:
            raise EpisodeError(f"demos.dataset {src} holds no complete episodes")
        for i, name in enumerate(source.names):
            hooks.check_cancel()
            source.load(name)  # a truncated or malformed episode fails here, naming it, not in the middle of stage1
            hooks.on_progress(0.5 * (i + 1) / len(source), f"checked {i + 1}/{len(source)} episodes")
    except EpisodeError as e:  # named as the dataset the job gave, not as its copy
        shutil.rmtree(tmp, ignore_errors=True)
        raise EpisodeError(str(e).replace(str(tmp), str(src))) from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    n, task = len(source), source.task
    shutil.rmtree(final, ignore_errors=True)
    tmp.rename(final)  # the dataset appears whole or not at all
    if task != spec.task:
        hooks.on_log(f"demos: the dataset's task is {task!r}, the job's {spec.task!r}; "
                     "the eval stage runs the job's task in simulation")
    hooks.on_log(f"demos: {n} episodes of {task} from {src}")
    return {"episodes": n, "task": task, "path": str(final), "source": str(src)}
