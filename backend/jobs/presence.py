"""Which queues live workers serve: each worker process beats into the ``workers`` table
(``backend.worker.presence``), and the API tells from it that no live worker serves a queued job's queue instead
of letting the job wait silently. A worker silent for ``heartbeat_timeout_s`` no longer counts; its row is deleted
by another worker's beat once it is far older."""
from __future__ import annotations

from datetime import timedelta

from sqlalchemy import delete, select
from sqlalchemy.orm import Session

from backend.db import utcnow
from backend.jobs.models import WorkerBeat
from backend.settings import Settings

FORGET_AFTER = 10  # heartbeat timeouts after which a silent worker's row is deleted


def beat(session: Session, name: str, host: str, queues: list[str], settings: Settings) -> None:
    row = session.get(WorkerBeat, name)
    now = utcnow()
    if row is None:
        session.add(WorkerBeat(name=name, host=host, queues=list(queues), started_at=now, heartbeat_at=now))
    else:
        row.heartbeat_at, row.queues = now, list(queues)
    session.execute(delete(WorkerBeat).where(
        WorkerBeat.heartbeat_at < now - timedelta(seconds=FORGET_AFTER * settings.heartbeat_timeout_s)))
    session.commit()


def live_queues(session: Session, settings: Settings) -> set[str]:
    cutoff = utcnow() - timedelta(seconds=settings.heartbeat_timeout_s)
    out: set[str] = set()
    for queues in session.scalars(select(WorkerBeat.queues).where(WorkerBeat.heartbeat_at >= cutoff)):
        out.update(queues or [])
    return out


def mark_served(session: Session, jobs, settings: Settings):
    """Set ``queue_served`` on each queued job (read by ``JobOut``); returns ``jobs``."""
    waiting = [j for j in jobs if j.status == "queued" and j.queue]
    if waiting:
        live = live_queues(session, settings)
        for j in waiting:
            j.queue_served = j.queue in live
    return jobs
