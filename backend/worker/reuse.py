"""Link a source job's finished stages into a new job's run folder (``from_job``, ``backend.jobs.reuse``).

Each file of ``SOURCE/<stage>/`` becomes a symlink at ``RUN/<stage>/`` (the folders are real ones of the new
run): the pipeline and the run-folder finders (``fardp.pipeline.stage_done``, ``fardp.rundir.RunDir``) find the
stage done and its checkpoints where they always look, and whatever the new job writes lands in its own folder.
A symlink, not a copy (checkpoints are large) and not a hard link: the pipeline's writes replace files
atomically (``os.replace``), which swaps a link without touching its target, and a link shows where it points.
"""
from __future__ import annotations

import os
from pathlib import Path


def link_stage(source_workdir: Path, workdir: Path, stage: str) -> int:
    """Links ``SOURCE/<stage>/**`` into ``RUN/<stage>/``; returns how many files. The targets are resolved, so a
    source that reused the stage itself links to the job that ran it."""
    src = Path(source_workdir) / stage
    if not src.is_dir():
        raise FileNotFoundError(f"the source run folder {source_workdir} has no {stage}/ (was it deleted?)")
    n = 0
    for path in sorted(src.rglob("*")):
        if path.is_dir():
            continue
        dst = Path(workdir) / stage / path.relative_to(src)
        dst.parent.mkdir(parents=True, exist_ok=True)
        target = path.resolve()
        if dst.is_symlink() and Path(os.readlink(dst)) == target:
            n += 1
            continue  # a retry: linked by an earlier attempt
        if dst.exists() or dst.is_symlink():
            dst.unlink()
        dst.symlink_to(target)
        n += 1
    return n
