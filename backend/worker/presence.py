"""Live workers and the queues they serve: each worker process beats into the ``workers`` table every
``heartbeat_interval_s`` from a thread of its main process (started on Celery's ``worker_ready``, removed on
``worker_shutdown``), so that the API can say that no live worker serves a queued job's queue instead of letting
the job wait silently. A worker killed without a shutdown stops beating; after ``heartbeat_timeout_s`` it no longer
counts, and its row is deleted by the next live worker's beat once it is far older."""
from __future__ import annotations

import logging
import os
import threading
from datetime import timedelta

from sqlalchemy import delete, select
from sqlalchemy.orm import Session

from backend.db import make_engine, make_session_factory, utcnow
from backend.settings import Settings
from backend.worker.models import WorkerBeat

log = logging.getLogger(__name__)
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


class Presence:
    """The beating thread of one worker process."""

    def __init__(self, settings: Settings):
        from backend.worker.runner import host_name, worker_name

        self.settings = settings
        self.name, self.host = worker_name(settings), host_name(settings)
        self.queues = settings.served_queues
        self.stop_event = threading.Event()
        self.engine = make_engine(settings.resolved_database_url, settings.sqlite_busy_timeout_ms)
        self.sf = make_session_factory(self.engine)
        self.thread = threading.Thread(target=self._run, name="worker-presence", daemon=True)

    def start(self) -> "Presence":
        self._beat()
        self.thread.start()
        return self

    def _beat(self) -> None:
        try:
            with self.sf() as s:
                beat(s, self.name, self.host, self.queues, self.settings)
        except Exception:  # noqa: BLE001 - a busy database: next beat
            log.exception("worker presence beat failed")

    def _run(self) -> None:
        while not self.stop_event.wait(self.settings.heartbeat_interval_s):
            self._beat()

    def stop(self) -> None:
        self.stop_event.set()
        try:
            with self.sf() as s:
                s.execute(delete(WorkerBeat).where(WorkerBeat.name == self.name))
                s.commit()
        except Exception:  # noqa: BLE001
            log.exception("could not remove worker %s from the workers table (pid %s)", self.name, os.getpid())
        self.engine.dispose()
