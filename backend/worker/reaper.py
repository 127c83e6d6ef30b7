"""The reaper: a running job whose heartbeat stopped belongs to a dead worker (SIGKILL, OOM,
power loss — the embedded broker cannot redeliver its message). It is requeued as a new attempt
while attempts remain, else marked ``lost``. A stale delivery of the old attempt is ignored by
the worker's claim, and the new attempt resumes from the stages' DONE.json and checkpoints."""
from __future__ import annotations

import logging
import threading
from datetime import timedelta

from sqlalchemy import select, update
from sqlalchemy.orm import Session, sessionmaker

from backend.db import utcnow
from backend.jobs.dispatch import resend, send_and_record
from backend.jobs.models import Job, JobStage
from backend.settings import Settings

log = logging.getLogger(__name__)


def reap(session_factory: sessionmaker[Session], settings: Settings, dispatcher) -> list[tuple[int, str]]:
    """One pass; returns (job id, new status) for each job it touched."""
    cutoff = utcnow() - timedelta(seconds=settings.heartbeat_timeout_s)
    touched, to_send = [], []
    with session_factory() as session:
        stale = session.execute(
            select(Job.id, Job.attempt, Job.worker, Job.cancel_requested)
            .where(Job.status == "running", Job.heartbeat_at < cutoff)).all()
        for job_id, attempt, worker, cancel in stale:
            requeue = attempt < settings.max_attempts and not cancel
            final = "cancelled" if cancel else "lost"
            values = dict(status="queued" if requeue else final, worker=None, updated_at=utcnow(),
                          message=f"worker {worker} stopped heartbeating; " + (
                              f"requeued as attempt {attempt + 1}" if requeue else
                              "it had been asked to cancel" if cancel else "no attempts left"))
            if requeue:
                values["attempt"] = attempt + 1
                values["dispatched_at"] = None
            else:
                values["finished_at"] = utcnow()
            # the WHERE makes two reapers (two API replicas) race safely: one wins, one updates 0 rows
            res = session.execute(update(Job).where(Job.id == job_id, Job.status == "running",
                                                    Job.attempt == attempt).values(**values))
            if res.rowcount != 1:
                continue
            session.execute(update(JobStage).where(JobStage.job_id == job_id, JobStage.status == "running")
                            .values(status="pending" if requeue else "cancelled" if cancel else "failed"))
            touched.append((job_id, values["status"]))
            if requeue:
                to_send.append((job_id, attempt + 1))
        session.commit()
    for job_id, attempt in to_send:  # only after the commit
        send_and_record(session.get_bind(), dispatcher, job_id, attempt)
    for job_id, status in touched:
        log.warning("reaper: job %s -> %s", job_id, status)
    return touched


def reaper_loop(session_factory, settings: Settings, dispatcher, stop: threading.Event) -> None:
    while not stop.wait(settings.reaper_interval_s):
        try:
            reap(session_factory, settings, dispatcher)
        except Exception:  # a locked database must not kill the loop
            log.exception("reaper pass failed")
        try:
            resend(session_factory, settings, dispatcher)
        except Exception:
            log.exception("outbox pass failed")
        try:  # queue the campaigns' jobs whose sources have finished (backend.campaigns)
            from backend.campaigns.service import advance_all

            advance_all(session_factory, settings, dispatcher)
        except Exception:
            log.exception("campaign pass failed")
