"""Server-sent events: job progress and new trials.

API, workers and other API replicas are separate processes, so the stream polls the database
(cheap indexed queries on ``jobs.updated_at`` and ``trials.id``, see ``feed.ChangeFeed``) instead of an
in-process bus. Every event carries the feed's cursor as its SSE ``id``: a browser's EventSource sends it
back as ``Last-Event-ID`` when it reconnects, and the stream resumes there, so a dropped connection loses
no change. Delivery is at least once: after a reconnect, a job row changed in the last
``feed.GRACE`` may be sent again (job events carry the row's state, so a repeat is harmless).

A stream is an async generator on the event loop: it holds no worker thread while it waits. Its database
reads (the feed's poll, the token check) run in a few threads of their own (``FARDP_EVENTS_DB_THREADS``), so
any number of open streams leaves the thread pool of ordinary requests free. Open streams are capped per
user and in all (``backend.slots``: 429 beyond), and a stream checks its token before it delivers anything,
so a revoked token or an ended session receives nothing more.
"""
from __future__ import annotations

import asyncio
import json
import time
import weakref

import anyio.to_thread
from anyio import CapacityLimiter
from fastapi import APIRouter, Header, Query, Request
from sse_starlette.sse import EventSourceResponse
from starlette.concurrency import run_in_threadpool

from backend.bounds import QueryId
from backend.auth import session as web_session
from backend.auth.models import ROLES
from backend.auth.service import user_for_token_id
from backend.auth.deps import Viewer
from backend.deps import SessionDep
from backend.events.feed import ChangeFeed
from backend import slots

router = APIRouter(tags=["events"])
REVOKED = {"event": "error", "data": json.dumps({"detail": "invalid or revoked API token", "status": 401})}


def stream_slots(app) -> slots.Slots:
    return slots.of(app, "event stream", lambda settings: slots.Slots(
        "event stream", settings.events_max_per_user, settings.events_max_concurrent, "FARDP_EVENTS_MAX_PER_USER",
        "FARDP_EVENTS_MAX_CONCURRENT"))


_limiters: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


async def _in_stream_thread(app, fn, *args):
    """``fn(*args)`` in one of the streams' own threads (a limiter per app and event loop)."""
    per_loop = _limiters.setdefault(app, weakref.WeakKeyDictionary())
    loop = asyncio.get_running_loop()
    if loop not in per_loop:
        per_loop[loop] = CapacityLimiter(app.state.settings.events_db_threads)
    return await anyio.to_thread.run_sync(fn, *args, limiter=per_loop[loop])


class StreamResponse(EventSourceResponse):
    """Frees the stream's slot when the response ends, however it ends."""

    def __init__(self, content, release, **kw):
        self._release = release
        super().__init__(content, **kw)

    async def __call__(self, scope, receive, send):
        try:
            await super().__call__(scope, receive, send)
        finally:
            self._release()


@router.get("/events", response_class=EventSourceResponse)
async def events(request: Request, user: Viewer, session: SessionDep, job_id: QueryId = None,
                 max_events: int | None = Query(None, ge=1, le=1_000_000, description="close after this many events"),
                 timeout_s: float | None = Query(None, gt=0, le=86_400, allow_inf_nan=False,
                                                 description="close after this many seconds"),
                 last_event_id: str | None = Header(None, max_length=200,
                                                    description="resume after this event (sent on reconnect)")):
    """``event: job`` (a job row changed) and ``event: trial`` (a trial was stored).
    Pass the token as ``?token=`` from a browser EventSource. A user may hold ``FARDP_EVENTS_MAX_PER_USER``
    streams open at once, the server ``FARDP_EVENTS_MAX_CONCURRENT``: beyond, a 429."""
    app = request.app
    factory = request.app.state.session_factory
    settings = request.app.state.settings
    poll = settings.events_poll_s
    token_id = request.state.token_id  # the bearer token's, or the one the session cookie names

    cookie = getattr(request.state, "session_cookie", None)  # set when the session cookie signed it in

    def still_allowed() -> bool:
        with factory() as s:
            if cookie:  # signing out (or revoking the token) ends the stream too
                found = web_session.lookup(s, settings, cookie)
                user = found[0] if found else None
            else:
                user = user_for_token_id(s, token_id)
            return user is not None and ROLES.index(user.role) >= ROLES.index("viewer")

    def news_if_allowed(recheck: bool):
        """The feed's news, or None when the token no longer lets it be delivered. A stream lives for hours:
        its token is checked before any news goes out (after the read, so that a revocation committed before
        the check stops it) and every events_auth_recheck_s while there is none."""
        news = feed.poll()
        if (recheck or news[0] or news[1]) and not still_allowed():
            return None
        return news

    release = stream_slots(app).take(user.id)
    # the request's own session has done its work (the token check): give its pooled connection back now,
    # not after waiting for a stream thread, or many streams opening at once would hold every connection
    await run_in_threadpool(session.close)
    try:
        # The starting point is taken now, before the response starts: a change made right after the
        # request was answered is never missed.
        if last_event_id:
            feed = ChangeFeed.resuming(factory, last_event_id, job_id)
        else:
            feed = await _in_stream_thread(app, ChangeFeed.starting_now, factory, job_id)
    except BaseException:
        release()
        raise

    async def stream():
        sent, start = 0, time.monotonic()
        checked = start
        while True:
            if await request.is_disconnected():
                return
            now = time.monotonic()
            if now - start > settings.events_max_s:
                return  # EventSource reconnects by itself, with Last-Event-ID; nothing is lost
            recheck = now - checked >= settings.events_auth_recheck_s
            checked = now if recheck else checked
            trials_before = feed.since_trial
            news = await _in_stream_thread(app, news_if_allowed, recheck)
            if news is None:
                yield REVOKED
                return
            jobs, trials = news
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

    return StreamResponse(stream(), release, ping=15)
