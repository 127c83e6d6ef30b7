"""Server-sent events: job progress and new trials.

API, workers and other API replicas are separate processes, so the stream polls the database
(cheap indexed queries on ``jobs.updated_at`` and ``trials.id``, see ``feed.ChangeFeed``) instead of an
in-process bus. Every event carries the feed's cursor as its SSE ``id``: a browser's EventSource sends it
back as ``Last-Event-ID`` when it reconnects, and the stream resumes there, so a dropped connection loses
no change. Delivery is at least once: after a reconnect, a job row changed in the last
``feed.GRACE`` may be sent again (job events carry the row's state, so a repeat is harmless).
"""
from __future__ import annotations

import asyncio
import json
import time

from fastapi import APIRouter, Header, Query, Request
from sse_starlette.sse import EventSourceResponse
from starlette.concurrency import run_in_threadpool

from backend.deps import Viewer
from backend.events.feed import ChangeFeed

router = APIRouter(tags=["events"])


@router.get("/events", response_class=EventSourceResponse)
async def events(request: Request, _: Viewer, job_id: int | None = None,
                 max_events: int | None = Query(None, ge=1, description="close after this many events"),
                 timeout_s: float | None = Query(None, gt=0, description="close after this many seconds"),
                 last_event_id: str | None = Header(None, description="resume after this event (sent on reconnect)")):
    """``event: job`` (a job row changed) and ``event: trial`` (a trial was stored).
    Pass the token as ``?token=`` from a browser EventSource."""
    factory = request.app.state.session_factory
    poll = request.app.state.settings.events_poll_s
    # The starting point is taken now, before the response starts: a change made right after the
    # request was answered is never missed.
    if last_event_id:
        feed = ChangeFeed.resuming(factory, last_event_id, job_id)
    else:
        feed = await run_in_threadpool(ChangeFeed.starting_now, factory, job_id)

    async def stream():
        sent, start = 0, time.monotonic()
        while True:
            if await request.is_disconnected():
                return
            trials_before = feed.since_trial
            jobs, trials = await run_in_threadpool(feed.poll)
            # each event's id resumes right after it (job rows inside the feed's window are re-read anyway)
            for ev in jobs:
                yield {"event": "job", "data": json.dumps(ev), "id": feed.cursor(trials_before)}
                sent += 1
            for ev in trials:
                yield {"event": "trial", "data": json.dumps(ev), "id": feed.cursor(ev["id"])}
                sent += 1
            if (max_events and sent >= max_events) or (timeout_s and time.monotonic() - start > timeout_s):
                return
            await asyncio.sleep(poll)

    return EventSourceResponse(stream(), ping=15)
