"""Hands a job to Celery. The message carries only ``(job_id, attempt)``; the row says the rest.

The job row is also the outbox: ``dispatched_at`` is null until the broker has taken the message. A send
that fails (the broker is down) leaves the job queued with the message "waiting for broker", and the
reaper's outbox pass (``resend``) sends it again, as it does for a job that was handed over but that no
worker has claimed for ``FARDP_RESEND_UNCLAIMED_S`` (a message lost with a SIGKILLed worker on the embedded
broker). A repeated message is harmless: only a delivery of the current attempt can claim a queued row.
"""
from __future__ import annotations

import logging
from datetime import timedelta
from functools import cached_property

from sqlalchemy import or_, select, update
from sqlalchemy.orm import Session

from backend.db import utcnow
from backend.settings import Settings

log = logging.getLogger(__name__)
RUN_JOB = "fardp_lab.run_job"


class Dispatcher:
    def __init__(self, settings: Settings):
        self.settings = settings

    @cached_property
    def celery(self):
        from backend.broker import make_celery

        return make_celery(self.settings)

    def send(self, job_id: int, attempt: int, queue: str | None = None) -> None:
        """Raises if the broker does not take the message (callers record that in the row). ``queue``: the
        Celery queue the job's next stage waits on (``backend.jobs.routing``); Celery routes the message there
        and only workers consuming that queue (``fardp-lab worker --queues``) receive it."""
        self.celery.send_task(RUN_JOB, args=[job_id, attempt], queue=queue or self.settings.queue)

    send_to = send


class NullDispatcher:
    """For API tests without a broker: remembers what would have been sent."""

    def __init__(self):
        self.sent: list[tuple[int, int]] = []
        self.queues: list[str | None] = []

    def send(self, job_id: int, attempt: int) -> None:
        self.sent.append((job_id, attempt))

    def send_to(self, job_id: int, attempt: int, queue: str | None = None) -> None:
        self.send(job_id, attempt)
        self.queues.append(queue)


def send_and_record(bind, dispatcher, job_id: int, attempt: int) -> bool:
    """Send one job and write the outcome into its row (guarded by the attempt); never raises."""
    from backend.jobs.models import Job

    try:
        send_to = getattr(dispatcher, "send_to", None)
        if send_to is None:  # a dispatcher that knows one queue
            dispatcher.send(job_id, attempt)
        else:
            with Session(bind=bind) as s:
                queue = s.scalar(select(Job.queue).where(Job.id == job_id))
            send_to(job_id, attempt, queue)
        ok, values = True, dict(dispatched_at=utcnow())
    except Exception as e:  # noqa: BLE001 - the row stays queued; the outbox pass sends it again
        log.warning("could not enqueue job %s (attempt %s): %s", job_id, attempt, e)
        ok, values = False, dict(message=f"waiting for broker ({type(e).__name__}: {e})"[:2000], updated_at=utcnow())
    try:
        with Session(bind=bind) as s:
            s.execute(update(Job).where(Job.id == job_id, Job.attempt == attempt, Job.status == "queued")
                      .values(**values))
            s.commit()
    except Exception:  # noqa: BLE001 - a busy database: the outbox pass will see the row again
        log.exception("could not record the dispatch of job %s", job_id)
    return ok


def resend(session_factory, settings: Settings, dispatcher) -> list[int]:
    """The outbox pass: queued jobs the broker never took (after ``dispatch_retry_s``), or that no worker
    has claimed for ``resend_unclaimed_s``, are sent again. Returns their ids."""
    from backend.jobs.models import Job

    now = utcnow()
    with session_factory() as s:
        rows = s.execute(select(Job.id, Job.attempt).where(
            Job.status == "queued", Job.cancel_requested.is_(False),
            or_(Job.dispatched_at.is_(None) & (Job.updated_at < now - timedelta(seconds=settings.dispatch_retry_s)),
                Job.dispatched_at < now - timedelta(seconds=settings.resend_unclaimed_s)))
            .order_by(Job.id).limit(100)).all()
        bind = s.get_bind()
    sent = []
    for job_id, attempt in rows:
        if send_and_record(bind, dispatcher, job_id, attempt):
            sent.append(job_id)
            with session_factory() as s:
                s.execute(update(Job).where(Job.id == job_id, Job.attempt == attempt, Job.status == "queued")
                          .values(message=f"sent to the broker again (attempt {attempt})", updated_at=utcnow()))
                s.commit()
    return sent
