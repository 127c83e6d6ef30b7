"""Checkpoint retention: a training stage reports a checkpoint at every periodic save (the tiny preset every 30
steps), and the store kept a copy of each, forever. After each registration the store keeps the newest
``keep`` of that stage of that job (the lab setting ``keep_checkpoints``; 0 keeps all): the final one and the
last before it by default. Resume does not need the older copies: a stage resumes from the checkpoint in its
run folder, which it overwrites in place. A checkpoint another stage started from (Stage 2's and Stage 3's
Stage 1, their ``parent``) is kept whatever its age, so the lineage still reaches it."""
from __future__ import annotations

from sqlalchemy import select, update
from sqlalchemy.orm import Session

from backend.artifacts.models import Checkpoint
from backend.artifacts.models import RunFile


def prune(session: Session, job_id: int | None, stage: str, keep: int) -> list[str]:
    """Delete the rows of ``stage``'s checkpoints of ``job_id`` beyond the newest ``keep``; returns the store
    paths (relative to the root) that no row refers to any more, for :func:`remove_files` after the commit."""
    if keep <= 0 or job_id is None:
        return []
    rows = list(session.scalars(select(Checkpoint).where(Checkpoint.job_id == job_id, Checkpoint.stage == stage)
                                .order_by(Checkpoint.id.desc())))
    old = rows[keep:]
    if not old:
        return []
    old_ids = {r.id for r in old}
    # parents of another stage's checkpoints stay (cross-stage lineage); within the stage the chain is cut
    needed = set(session.scalars(select(Checkpoint.parent_id).where(
        Checkpoint.parent_id.in_(old_ids), Checkpoint.stage != stage)))
    gone = [r for r in old if r.id not in needed]
    if not gone:
        return []
    gone_ids = [r.id for r in gone]
    session.execute(update(Checkpoint).where(Checkpoint.parent_id.in_(gone_ids)).values(parent_id=None))
    paths = {r.path for r in gone}
    for r in gone:
        session.delete(r)
    session.flush()
    still = set(session.scalars(select(Checkpoint.path).where(Checkpoint.path.in_(paths))))
    # a run folder's file (its stage's newest checkpoint, a from_job reuse) keeps its object too
    still |= set(session.scalars(select(RunFile.key).where(RunFile.key.in_(paths))))
    return sorted(paths - still)  # a copy is content-addressed: another job's identical file keeps it


def remove_files(store, paths: list[str]) -> None:
    """Delete the objects (``store``: an ``ArtifactStore``, or a folder store's path). An object that a run
    folder still lists (``run_files``, its stage's checkpoint file) is the caller's to keep: see ``prune``."""
    from backend.artifacts.store import ArtifactStore

    store = store if isinstance(store, ArtifactStore) else ArtifactStore(str(store))
    for rel in paths:
        store.delete(rel)
