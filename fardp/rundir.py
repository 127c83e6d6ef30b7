"""A run folder: its one layout, the atomic checkpoint save and the finders (a ground-floor module, so that the
trainers that write a run and the policies that load one share them without importing each other).

Layout, written by the pipeline, the lab's worker and ``fardp train --out RUN``::

    RUN/config.yaml              the run's resolved experiment config
    RUN/<stage>/<name>.pt        a stage's checkpoint (stage1/stage1.pt, stage2/stage2.pt, stage1/dp.pt, ...)
    RUN/<stage>/DONE.json        a finished pipeline stage

Runs written before the layout was one may hold their checkpoints flat (``RUN/stage1.pt``); the finders read
both. Checkpoints are written atomically (temp file + rename) so a crash never leaves a half-written file under
the real name; the resolved experiment config is stored verbatim in each.

A *weights folder* (``fardp export weights``) has the same layout, so that every policy loads it as a run; its
checkpoints hold only what a policy reads (format ``fardp-weights-1``: the EMA weights in float16, config,
normaliser, model kwargs; no optimiser, scheduler or RNG state), and its ``manifest.json`` names each file's
sha256. :func:`load` checks the whole manifest before reading such a file (a changed file is refused, named)
and casts its float16 tensors back to float32, so that the policy's arithmetic stays float32 as for a run.
"""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import torch

from fardp.vocabulary.stages import TRAINING_STAGES

FORMAT = "fardp-ckpt-1"
CONFIG_FILE = "config.yaml"
STAGES = TRAINING_STAGES  # the folders a run's checkpoints live in
WEIGHTS_FORMAT = "fardp-weights-1"
MANIFEST_FILE = "manifest.json"


class ManifestError(ValueError):
    """A weights folder's file does not match its manifest (changed, missing or not listed)."""


def save_atomic(obj: dict, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with open(tmp, "wb") as f:
        torch.save({"format": FORMAT, **obj}, f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return path


def load(path: str | Path) -> dict:
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"checkpoint {path} does not exist")
    root = weights_root(path)
    if root is not None:  # a weights folder: its files are checked before any is unpickled
        verify_manifest(root)
        ck = torch.load(path, map_location="cpu", weights_only=True)
        if not isinstance(ck, dict) or ck.get("format") != WEIGHTS_FORMAT:
            raise ValueError(f"{path} is not a fardp weights file")
        return _to_float32(ck)
    ck = torch.load(path, map_location="cpu", weights_only=False)
    if not isinstance(ck, dict) or ck.get("format") != FORMAT:
        raise ValueError(f"{path} is not a fardp checkpoint")
    return ck


def _to_float32(obj):
    if isinstance(obj, torch.Tensor):
        return obj.float() if obj.dtype == torch.float16 else obj
    if isinstance(obj, dict):
        return {k: _to_float32(v) for k, v in obj.items()}
    return obj


def weights_root(path: str | Path) -> Path | None:
    """The weights folder a checkpoint file lies in (``DIR/<stage>/<file>`` beside ``DIR/manifest.json``), or None."""
    path = Path(path)
    folders = ([path.parent.parent] if path.parent.name in STAGES else []) + [path.parent]
    for folder in folders:
        m = folder / MANIFEST_FILE
        # another tool's manifest.json beside a training run is not ours: only a weights manifest counts
        if m.exists() and WEIGHTS_FORMAT in m.read_text(errors="replace"):
            return folder
    return None


def read_manifest(root: str | Path) -> dict | None:
    p = Path(root) / MANIFEST_FILE
    return json.loads(p.read_text()) if p.exists() else None


def verify_manifest(root: str | Path) -> dict:
    """Check every file of a weights folder against its manifest's sha256; raise ManifestError naming the first
    changed, missing or unlisted file. Returns the manifest."""
    root = Path(root)
    manifest = read_manifest(root)
    if manifest is None:
        raise ManifestError(f"{root} has no {MANIFEST_FILE}")
    listed = manifest.get("files", {})
    for rel, want in listed.items():
        p = root / rel
        if not p.is_file():
            raise ManifestError(f"{p} is listed in {root / MANIFEST_FILE} but missing")
        if sha256(p) != want:
            raise ManifestError(f"{p} does not match the sha256 in {root / MANIFEST_FILE} (changed since export)")
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root).as_posix()
        if p.is_file() and rel != MANIFEST_FILE and rel.split("/")[0] in STAGES and rel not in listed:
            raise ManifestError(f"{p} is not listed in {root / MANIFEST_FILE}")
    return manifest


def sha256(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


class RunDir:
    """The folder of one run (``RunDir(path)``): where each stage writes and where a loader finds a checkpoint."""

    def __init__(self, root: str | Path):
        self.root = Path(root)

    def __repr__(self) -> str:
        return f"RunDir({str(self.root)!r})"

    @property
    def config_path(self) -> Path:
        return self.root / CONFIG_FILE

    def stage_dir(self, stage: str) -> Path:
        return self.root / stage

    def checkpoint_path(self, stage: str, name: str | None = None) -> Path:
        """Where a stage's checkpoint is written (the one layout): ``RUN/<stage>/<name>``."""
        return self.stage_dir(stage) / (name or f"{stage}.pt")

    def find_optional(self, stage: str, name: str | None = None) -> Path | None:
        """A stage's checkpoint, in the layout or flat (older runs, ``fardp train --out`` before), or None."""
        name = name or f"{stage}.pt"
        for p in (self.checkpoint_path(stage, name), self.root / name):
            if p.exists():
                return p
        return None

    def find(self, stage: str, name: str | None = None) -> Path:
        p = self.find_optional(stage, name)
        if p is None:
            name = name or f"{stage}.pt"
            raise FileNotFoundError(f"no {name} in {self.root} or {self.stage_dir(stage)}")
        return p

    def any_checkpoint(self) -> Path:
        """The first checkpoint of the run (Stage 1's first): the one whose stored config describes the run."""
        for folder in (self.stage_dir("stage1"), self.root, self.stage_dir("stage3")):
            for p in sorted(folder.glob("*.pt")):
                return p
        raise FileNotFoundError(f"no checkpoint in {self.root} (looked in stage1/, ./ and stage3/)")

    def manifest(self) -> dict | None:
        """A weights folder's manifest (method, task, files), or None for a training run."""
        return read_manifest(self.root)

    def stored_config(self) -> dict:
        """The experiment config (a dict) stored with the run's checkpoints."""
        return load(self.any_checkpoint())["config"]

    def run_config(self) -> dict:
        """The run's one config (a dict): ``RUN/config.yaml``, as the last command or job on the run resolved it.
        A folder without one (written before every command wrote it) falls back to its checkpoints' copy. A
        weights folder's files are checked against its manifest first, as a checkpoint's load would."""
        import yaml

        if not self.config_path.exists():
            return self.stored_config()
        if weights_root(self.config_path) is not None:
            verify_manifest(self.root)
        data = yaml.safe_load(self.config_path.read_text())
        if not isinstance(data, dict):
            raise ValueError(f"{self.config_path} is not a config mapping")
        return data


def method_checkpoint_name(method: str) -> str:
    """The file a method trained by the shared network trainer saves in its stage's folder (``stage1/dp.pt``)."""
    return f"{method}.pt"


def as_rundir(run: "str | Path | RunDir") -> RunDir:
    return run if isinstance(run, RunDir) else RunDir(run)
