"""Server-sent events: job progress and new trials.

API, workers and other API replicas are separate processes, so the stream polls the database
(cheap indexed queries on ``jobs.updated_at`` and ``trials.id``) instead of an in-process bus.
"""
from __future__ import annotations

import asyncio
import json
import time

from fastapi import APIRouter, Query, Request
from sqlalchemy import func, select
from sse_starlette.sse import EventSourceResponse
from starlette.concurrency import run_in_threadpool

from backend.deps import Viewer
from backend.jobs.models import Job
from backend.trials.models import Trial

router = APIRouter(tags=["events"])


def _job_event(job: Job) -> dict:
    return {"id": job.id, "status": job.status, "progress": job.progress, "current_stage": job.current_stage,
            "message": job.message, "metrics": job.metrics, "attempt": job.attempt,
            "updated_at": job.updated_at.isoformat()}


def _trial_event(t: Trial) -> dict:
    return {"id": t.id, "uid": t.uid, "task": t.task, "method": t.method, "source": t.source,
            "outcome": t.eff_outcome, "job_id": t.job_id, "experiment_id": t.experiment_id}


@router.get("/events", response_class=EventSourceResponse)
async def events(request: Request, _: Viewer, job_id: int | None = None,
                 max_events: int | None = Query(None, ge=1, description="close after this many events"),
                 timeout_s: float | None = Query(None, gt=0, description="close after this many seconds")):
    """``event: job`` (a job row changed) and ``event: trial`` (a trial was stored).
    Pass the token as ``?token=`` from a browser EventSource."""
    factory = request.app.state.session_factory
    poll = request.app.state.settings.events_poll_s

    def snapshot():
        with factory() as s:
            return s.scalar(select(func.max(Job.updated_at))), s.scalar(select(func.max(Trial.id))) or 0

    def changes(since_job, since_trial):
        with factory() as s:
            jq = select(Job).order_by(Job.updated_at)
            if since_job is not None:
                jq = jq.where(Job.updated_at > since_job)
            if job_id is not None:
                jq = jq.where(Job.id == job_id)
            tq = select(Trial).where(Trial.id > since_trial).order_by(Trial.id).limit(500)
            if job_id is not None:
                tq = tq.where(Trial.job_id == job_id)
            return [_job_event(j) for j in s.scalars(jq.limit(500))], [_trial_event(t) for t in s.scalars(tq)]

    # The starting point is taken now, before the response starts: a change made right after the
    # request was answered is never missed.
    first_job, first_trial = await run_in_threadpool(snapshot)

    async def stream():
        since_job, since_trial = first_job, first_trial
        sent, start = 0, time.monotonic()
        while True:
            if await request.is_disconnected():
                return
            jobs, trials = await run_in_threadpool(changes, since_job, since_trial)
            for ev in jobs:
                since_job = max(since_job, _parse(ev["updated_at"])) if since_job else _parse(ev["updated_at"])
                yield {"event": "job", "data": json.dumps(ev)}
                sent += 1
            for ev in trials:
                since_trial = max(since_trial, ev["id"])
                yield {"event": "trial", "data": json.dumps(ev)}
                sent += 1
            if (max_events and sent >= max_events) or (timeout_s and time.monotonic() - start > timeout_s):
                return
            await asyncio.sleep(poll)

    return EventSourceResponse(stream(), ping=15)


def _parse(iso: str):
    from datetime import datetime

    return datetime.fromisoformat(iso)
