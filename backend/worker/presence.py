"""A worker process's presence: it beats into the ``workers`` table with the queues it serves every
``heartbeat_interval_s`` from a thread of its main process (started on Celery's ``worker_ready``, its row removed
on ``worker_shutdown``); ``backend.jobs.presence`` reads it. A worker killed without a shutdown stops beating."""
from __future__ import annotations

import logging
import os
import threading

from sqlalchemy import delete

from backend.db import make_engine, make_session_factory
from backend.jobs.presence import beat
from backend.settings import Settings
from backend.jobs.models import WorkerBeat

log = logging.getLogger(__name__)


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
