"""What a stage ran on, recorded beside its result so that a trial can be traced back to its code and demos:
the git commit of the code the worker imported, and for the demos stage the sha256 of the dataset it wrote
(``fardp.data.episodes.dataset_hash``: two runs share demos exactly when the hashes match); and the torch
threads and OpenMP wait policy it ran with (``fardp.threads``; the job page's stage table shows the threads)."""
from __future__ import annotations

from pathlib import Path

from fardp import threads
from fardp.provenance import code_commit  # the one answer to "which commit ran" (FARDP_COMMIT, else git)

DEMOS_DATASET = Path("demos") / "demos.zarr"  # where the demos stage writes and the training stages read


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
