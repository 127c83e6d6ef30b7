"""A training a lab did not finish, carried to the next lab as files to commit, where it goes on from its last
checkpoint instead of from step 0.

A campaign's trainings can outlast the lab that runs them (machines lent for a few hours: one FA-RDP training
of the replicate campaign takes longer than that on two cores). ``fardp-lab campaign export-cells NAME --out DIR
--unfinished`` writes, for each training or distillation whose job has stored a checkpoint but not succeeded,
``DIR/unfinished/<task>/<row>/train_seed_<k>/``: the job's own run folder as the artifact store holds it (the
DONE markers and files of its finished stages, the running stage's last checkpoint with its optimiser, EMA and
random-generator state), without the stages it reuses from its source (the demos, which the next lab makes again
and checks by their sha256) and without ``config.yaml`` (each job writes its own), and ``carried.json``
(:data:`FORMAT`: the node, the job's resolved config, the demos' sha256, the stage and step it stopped at, where
it ran, every file's sha256). Stop the workers first (a graceful stop saves the current step): a running job's
folder is carried as its last periodic checkpoint left it.

``load`` (``fardp-lab import-results DIR --spec``) checks each folder against the campaign (its row, task and
training seed, the config the spec gives that training) and every file against its sha256, stores the files, and
keeps the list in ``carried_runs``; nothing is kept if one folder fails. When the campaign makes that node's job
(``backend.campaigns.service.advance``), ``attach`` lists the files in the job's run folder, so the job's first
attempt pulls them like any resumed attempt and goes on from the checkpoint; fardp's resume is exact, so the run
ends as the uninterrupted one would. The export removes the folder of a training once it has succeeded.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Callable

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.artifacts.models import RunFile
from backend.artifacts.store import sha256_of
from backend.campaigns.models import Campaign, CampaignNode, CarriedRun
from backend.db import utcnow
from backend.errors import AppError

UNFINISHED = "unfinished"
MANIFEST = "carried.json"
FORMAT = "fardp-unfinished-1"
KINDS = ("train", "distil")
NOT_CARRIED = ("config.yaml",)  # written by each job from its own row


def unfinished_path(root: Path, task: str, row: str, train_seed: int) -> Path:
    return Path(root) / UNFINISHED / task / row / f"train_seed_{train_seed}"


def folders(root: Path) -> list[Path]:
    """The carried runs under a campaign's folder (none for a file)."""
    base = Path(root) / UNFINISHED
    return sorted(p.parent for p in base.glob(f"*/*/train_seed_*/{MANIFEST}")) if base.is_dir() else []


def manifest_of(folder: Path) -> dict:
    try:
        m = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise AppError(f"{folder / MANIFEST}: not readable as a carried run ({e})", 422, "file") from None
    if not isinstance(m, dict) or m.get("format") != FORMAT:
        raise AppError(f"{folder / MANIFEST}: not a carried run (format {m.get('format') if isinstance(m, dict) else None!r}, "
                       f"expected {FORMAT!r})", 422, "file")
    return m


def _check_folder(folder: Path, m: dict, camp: Campaign, expected_key: Callable[[str, str, int], str]) -> None:
    from backend.campaigns.imports import stored_trained_key
    from backend.config_key import train_seed_of

    if m.get("campaign") != camp.name:
        raise AppError(f"{folder}: carried from the campaign {m.get('campaign')!r}, not {camp.name!r}", 422, "file")
    kind, row, task, seed = m.get("kind"), m.get("row"), m.get("task"), m.get("train_seed")
    if kind not in KINDS or m.get("node") != f"{kind}/{row}/{task}/{seed}":
        raise AppError(f"{folder}: names no training of the campaign (node {m.get('node')!r})", 422, "file")
    theirs = stored_trained_key(m.get("config") or {}, folder)
    if theirs != expected_key(row, task, seed) or train_seed_of(m["config"]) != seed:
        raise AppError(f"{folder}: trained under another config than the campaign {camp.name!r} gives {m['node']} "
                       "(its checkpoint would not go on as the spec's training)", 422, "file")
    for rel, sha in (m.get("files") or {}).items():
        path = folder / rel
        if not path.is_file():
            raise AppError(f"{folder}: {rel} is listed in {MANIFEST} but missing", 422, "file")
        if sha256_of(path) != sha:
            raise AppError(f"{folder}: {rel} is not the file {MANIFEST} lists (sha256 differs)", 422, "file")
    if not m.get("files"):
        raise AppError(f"{folder}: {MANIFEST} lists no files", 422, "file")


def load(session: Session, camp: Campaign, store, root: Path,
         expected_key: Callable[[str, str, int], str]) -> list[tuple[CarriedRun | None, dict, str]]:
    """Keep the carried runs under ``root`` for ``camp``'s nodes; ``expected_key(row, task, seed)``: the config
    key (trained part) the spec gives that training. Returns (row or None, manifest, what happened) per folder. A
    folder that fails its checks raises (the caller's transaction keeps nothing); one whose node already has a job
    in this lab is left alone (that job's own files count)."""
    out = []
    checked = [(f, manifest_of(f)) for f in folders(root)]
    for folder, m in checked:
        _check_folder(folder, m, camp, expected_key)
    for folder, m in checked:
        node = session.scalar(select(CampaignNode).where(CampaignNode.campaign_id == camp.id,
                                                         CampaignNode.key == m["node"]))
        if node is not None and node.job_id is not None:
            out.append((None, m, f"left alone: the lab has its own job {node.job_id} for it"))
            continue
        paths = sorted(m["files"])
        stored = store.put_files([(folder / rel, "objects") for rel in paths])
        files = [{"path": rel, "key": key, "sha256": sha, "size": size}
                 for rel, (key, sha, size) in zip(paths, stored)]
        row = session.scalar(select(CarriedRun).where(CarriedRun.campaign_id == camp.id, CarriedRun.key == m["node"]))
        if row is None:
            row = CarriedRun(campaign_id=camp.id, key=m["node"], created_at=utcnow())
            session.add(row)
        row.manifest, row.files, row.job_id = m, files, None
        session.flush()
        out.append((row, m, f"goes on from {m.get('stage')} step {m.get('step')} when its job is made"))
    return out


def history(session: Session, job) -> list[dict]:
    """Where the run of ``job`` (a training or distillation) came from before this lab, oldest first: one entry per
    lab it was carried out of ({"stage", "step", "export_commit", "run"}), [] for a run trained here from step 0.
    The steps up to each entry's were trained in that lab; its commit is the one that exported them (an unfinished
    stage records no commit of its own). Cells and weights name it beside ``training_commit``, the commit that
    finished the training, so that what they record is what trained the network."""
    if job is None:
        return []
    row = session.scalar(select(CarriedRun).where(CarriedRun.job_id == job.id))
    if row is None:
        return []
    m = row.manifest
    src = m.get("source") or {}
    return [*m.get("carried_from", []), {"stage": m.get("stage"), "step": m.get("step"),
                                         "export_commit": src.get("export_commit"), "run": src.get("run")}]


def attach(session: Session, camp: Campaign, key: str, job, demos_sha256: str | None) -> CarriedRun | None:
    """List the carried files of node ``key`` in the new ``job``'s run folder (before its first attempt), so that
    it goes on from them. Carried runs whose demos differ from this lab's (``demos_sha256``, as the demos job
    recorded it) are not used: the job starts from step 0 and its message says why."""
    row = session.scalar(select(CarriedRun).where(CarriedRun.campaign_id == camp.id, CarriedRun.key == key,
                                                  CarriedRun.job_id.is_(None)))
    if row is None:
        return None
    theirs = row.manifest.get("demos_sha256")
    if theirs and demos_sha256 and theirs != demos_sha256:
        job.message = (f"the run carried for {key} was trained on other demos (sha256 {theirs[:12]}, here "
                       f"{demos_sha256[:12]}): it starts from step 0")
        return None
    for f in row.files:
        session.add(RunFile(job_id=job.id, path=f["path"], key=f["key"], sha256=f["sha256"], size_bytes=f["size"],
                            updated_at=utcnow()))
    row.job_id = job.id
    src = row.manifest.get("source") or {}
    job.message = (f"goes on from {row.manifest.get('stage')} step {row.manifest.get('step')}, carried from "
                   f"{src.get('run', 'another lab')}")
    session.flush()
    return row
