"""What a stage ran on, recorded beside its result so that a trial can be traced back to its code and demos:
the git commit of the code the worker imported, and for the demos stage the sha256 of the dataset it wrote
(``fardp.data.episodes.dataset_hash``: two runs share demos exactly when the hashes match); and the torch
threads and OpenMP wait policy it ran with (``fardp.threads``; the job page's stage table shows the threads)."""
from __future__ import annotations

import os
import subprocess
from functools import lru_cache
from pathlib import Path

import fardp
from fardp import threads

DEMOS_DATASET = Path("demos") / "demos.zarr"  # where the demos stage writes and the training stages read


@lru_cache(maxsize=1)
def code_commit() -> str | None:
    """``FARDP_COMMIT`` (an image built without ``.git`` sets it), else ``git rev-parse HEAD`` of the checkout
    that ``fardp`` was imported from, with ``-dirty`` when it has uncommitted changes; None outside a checkout."""
    if os.environ.get("FARDP_COMMIT"):
        return os.environ["FARDP_COMMIT"]
    repo = Path(fardp.__file__).resolve().parent.parent
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=repo, capture_output=True, text=True, check=True,
                              timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", "fardp", "backend"],
                               cwd=repo, capture_output=True, text=True, check=True, timeout=30).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return f"{head}-dirty" if dirty else head or None


def demos_sha256(workdir: Path) -> str | None:
    from fardp.data.episodes import dataset_hash

    path = Path(workdir) / DEMOS_DATASET
    return dataset_hash(path) if path.is_dir() else None


def for_stage(stage: str, workdir: Path) -> dict:
    """The ``provenance`` entry of a stage's stored result."""
    out = {"commit": code_commit(), **threads.report()}  # called as the stage ends: the threads it ran with
    if stage == "demos":
        out["demos_sha256"] = demos_sha256(workdir)
    return out
