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

from backend.bounds import QueryId
from backend.auth.models import ROLES
from backend.auth.service import user_for_token_id
from backend.auth.deps import Viewer
from backend.events.feed import ChangeFeed

router = APIRouter(tags=["events"])


@router.get("/events", response_class=EventSourceResponse)
async def events(request: Request, _: Viewer, job_id: QueryId = None,
                 max_events: int | None = Query(None, ge=1, le=1_000_000, description="close after this many events"),
                 timeout_s: float | None = Query(None, gt=0, le=86_400, allow_inf_nan=False,
                                                 description="close after this many seconds"),
                 last_event_id: str | None = Header(None, max_length=200,
                                                    description="resume after this event (sent on reconnect)")):
    """``event: job`` (a job row changed) and ``event: trial`` (a trial was stored).
    Pass the token as ``?token=`` from a browser EventSource."""
    factory = request.app.state.session_factory
    settings = request.app.state.settings
    poll = settings.events_poll_s
    token_id = request.state.token_id  # the bearer token's, or the one the session cookie names

    def still_allowed() -> bool:
        # a stream lives for hours; its token is checked again every events_auth_recheck_s, so a revoked
        # token (or a user demoted below viewer) stops receiving within seconds
        with factory() as s:
            user = user_for_token_id(s, token_id)
            return user is not None and ROLES.index(user.role) >= ROLES.index("viewer")
    # The starting point is taken now, before the response starts: a change made right after the
    # request was answered is never missed.
    if last_event_id:
        feed = ChangeFeed.resuming(factory, last_event_id, job_id)
    else:
        feed = await run_in_threadpool(ChangeFeed.starting_now, factory, job_id)

    async def stream():
        sent, start = 0, time.monotonic()
        checked = start
        while True:
            if await request.is_disconnected():
                return
            now = time.monotonic()
            if now - checked >= settings.events_auth_recheck_s:
                checked = now
                if not await run_in_threadpool(still_allowed):
                    yield {"event": "error", "data": json.dumps({"detail": "invalid or revoked API token", "status": 401})}
                    return
            if now - start > settings.events_max_s:
                return  # EventSource reconnects by itself, with Last-Event-ID; nothing is lost
            trials_before = feed.since_trial
            jobs, trials = await run_in_threadpool(feed.poll)
            # each event's id resumes right after it (job rows inside the feed's window are re-read anyway)
            for ev in jobs:
                yield {"event": "job", "data": json.dumps(ev, allow_nan=False), "id": feed.cursor(trials_before)}
                sent += 1
            for ev in trials:
                yield {"event": "trial", "data": json.dumps(ev), "id": feed.cursor(ev["id"])}
                sent += 1
            if (max_events and sent >= max_events) or (timeout_s and time.monotonic() - start > timeout_s):
                return
            await asyncio.sleep(poll)

    return EventSourceResponse(stream(), ping=15)
