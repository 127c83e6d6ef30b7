"""The change feed behind ``/events``: which job rows changed and which trials were stored since a cursor.

Timestamps are taken in Python before a write commits, and the worker's stage thread, its heartbeat thread
and the API write concurrently, so a row can become visible with an ``updated_at`` older than one already
seen. A feed that only asked for ``updated_at > newest seen`` would skip that row for good (a job page
then stays on "running" after the job succeeded). The feed therefore re-reads a window of ``GRACE``
before its cursor and sends a row again only if its ``updated_at`` differs from what it sent.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime, timedelta, timezone

from sqlalchemy import func, select
from sqlalchemy.orm import Session, sessionmaker

from backend.jobs.models import Job
from backend.jobs.redact import redact
from backend.jsonsafe import finite
from backend.trials.models import Trial

GRACE = timedelta(seconds=10)
BATCH = 500


def job_event(job: Job) -> dict:
    return {"id": job.id, "status": job.status, "progress": job.progress, "current_stage": job.current_stage,
            "message": redact(job.message), "metrics": finite(job.metrics), "attempt": job.attempt,
            "updated_at": job.updated_at.isoformat()}


def trial_event(t: Trial) -> dict:
    return {"id": t.id, "uid": t.uid, "task": t.task, "method": t.method, "source": t.source,
            "outcome": t.eff_outcome, "job_id": t.job_id, "experiment_id": t.experiment_id}


@dataclass
class ChangeFeed:
    session_factory: sessionmaker[Session]
    job_id: int | None = None
    since_job: datetime | None = None  # newest updated_at sent (or seen at the start)
    since_trial: int = 0
    sent: dict[int, datetime] = field(default_factory=dict)  # job id -> the updated_at last sent, inside GRACE

    @classmethod
    def starting_now(cls, session_factory, job_id: int | None = None) -> "ChangeFeed":
        """Changes from now on: rows as they are now count as already sent."""
        feed = cls(session_factory, job_id)
        with session_factory() as s:
            feed.since_job = s.scalar(select(func.max(Job.updated_at)))
            feed.since_trial = s.scalar(select(func.max(Trial.id))) or 0
            if feed.since_job is not None:
                rows = s.execute(select(Job.id, Job.updated_at).where(Job.updated_at > feed.since_job - GRACE))
                feed.sent = {job_id: updated_at for job_id, updated_at in rows}
        return feed

    @classmethod
    def resuming(cls, session_factory, cursor: str, job_id: int | None = None) -> "ChangeFeed":
        """Changes after a cursor from ``cursor()`` (an EventSource's Last-Event-ID after a reconnect)."""
        job_part, _, trial_part = cursor.partition("|")
        try:
            since_job = datetime.fromisoformat(job_part) if job_part else None
            since_trial = int(trial_part or 0)
            if since_job is not None:  # ours are UTC and far from the ends of the calendar
                since_job = (since_job - GRACE).astimezone(timezone.utc) + GRACE
            if not 0 <= since_trial <= 2**31 - 1 or (since_job is not None and since_job.utcoffset() is None):
                raise ValueError(cursor)
        except (ValueError, OverflowError, TypeError):
            return cls.starting_now(session_factory, job_id)  # not one of ours: start afresh
        return cls(session_factory, job_id, since_job, since_trial)

    def cursor(self, trial_id: int | None = None) -> str:
        """Where a resumed feed starts: the newest job change sent, and ``trial_id`` (default: the newest)."""
        trial = self.since_trial if trial_id is None else trial_id
        return f"{self.since_job.isoformat() if self.since_job else ''}|{trial}"

    def poll(self) -> tuple[list[dict], list[dict]]:
        """Job events (rows that changed, oldest first) and trial events (new trials) since the last poll."""
        with self.session_factory() as s:
            jq = select(Job).order_by(Job.updated_at, Job.id).limit(BATCH)
            if self.since_job is not None:
                jq = jq.where(Job.updated_at > self.since_job - GRACE)
            tq = select(Trial).where(Trial.id > self.since_trial).order_by(Trial.id).limit(BATCH)
            if self.job_id is not None:
                jq, tq = jq.where(Job.id == self.job_id), tq.where(Trial.job_id == self.job_id)
            jobs = [j for j in s.scalars(jq) if self.sent.get(j.id) != j.updated_at]
            job_events = [job_event(j) for j in jobs]
            trial_events = [trial_event(t) for t in s.scalars(tq)]
        for j in jobs:
            self.sent[j.id] = j.updated_at
            self.since_job = j.updated_at if self.since_job is None else max(self.since_job, j.updated_at)
        if trial_events:
            self.since_trial = trial_events[-1]["id"]
        if self.since_job is not None:  # forget what fell out of the window
            self.sent = {k: v for k, v in self.sent.items() if v > self.since_job - GRACE}
        return job_events, trial_events
