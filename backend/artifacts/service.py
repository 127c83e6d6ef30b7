from __future__ import annotations

from pathlib import Path

from sqlalchemy import or_, select
from sqlalchemy.orm import Session

from backend.artifacts.models import Checkpoint
from backend.db import utcnow
from backend.errors import get_or_404


def register(session: Session, stored: tuple[str, str, int], job_id: int | None, workdir: Path, path: Path,
             meta: dict) -> Checkpoint:
    """Register a checkpoint a stage has finished writing, once per content. ``stored``: (key, sha256, size) of
    its copy in the artifact store, put before this transaction (``ArtifactStore.put_file`` / ``put_files``):
    no upload runs while the session may hold a write lock."""
    rel, sha, size = stored
    existing = session.scalar(select(Checkpoint).where(Checkpoint.job_id == job_id, Checkpoint.sha256 == sha))
    if existing is not None:
        return existing
    try:
        source = str(Path(path).resolve().relative_to(Path(workdir).resolve()))
    except ValueError:
        source = str(path)
    meta = {k: (v if isinstance(v, (int, float, str, bool, type(None), list, dict)) else str(v))
            for k, v in meta.items()}
    row = Checkpoint(job_id=job_id, stage=str(meta.get("stage", "")), sha256=sha, path=rel, source_path=source,
                     size_bytes=size, meta=meta, parent_id=_parent_id(session, job_id, workdir, meta.get("parent")),
                     created_at=utcnow())
    session.add(row)
    session.flush()
    return row


def _parent_id(session: Session, job_id: int | None, workdir: Path, parent) -> int | None:
    """``parent`` may name a checkpoint by sha256, by path, or by stage (its newest checkpoint)."""
    if not parent:
        return None
    parent = str(parent)
    try:
        rel = str(Path(parent).resolve().relative_to(Path(workdir).resolve()))
    except (ValueError, OSError):
        rel = parent
    row = session.scalar(
        select(Checkpoint).where(Checkpoint.job_id == job_id,
                                 or_(Checkpoint.sha256 == parent, Checkpoint.source_path == rel,
                                     Checkpoint.stage == parent))
        .order_by(Checkpoint.id.desc()).limit(1))
    return row.id if row else None


def for_job(session: Session, job_id: int) -> list[Checkpoint]:
    return list(session.scalars(select(Checkpoint).where(Checkpoint.job_id == job_id).order_by(Checkpoint.id)))


def get(session: Session, checkpoint_id: int) -> Checkpoint:
    return get_or_404(session, Checkpoint, checkpoint_id, "checkpoint")


def list_stmt(job_id: int | None = None, stage: str | None = None, sha256: str | None = None):
    stmt = select(Checkpoint).order_by(Checkpoint.id.desc())
    for col, val in ((Checkpoint.job_id, job_id), (Checkpoint.stage, stage), (Checkpoint.sha256, sha256)):
        if val is not None:
            stmt = stmt.where(col == val)
    return stmt
