"""Issue 43: open /events streams are capped per user and in all (429 beyond), they hold no worker thread of
ordinary requests (so /health answers at once with many streams open on a slow database), and a stream
delivers nothing once its token is revoked, whenever its periodic re-check would next run."""
from __future__ import annotations

import asyncio
import statistics
import threading
import time

import httpx

from backend.auth.models import User
from backend.events import endpoints as events
from backend.events.feed import ChangeFeed
from lab_helpers import Lab, trial
from lab_server import LiveServer


def _user_id(lab, role) -> int:
    with lab.app.state.session_factory() as s:
        return s.query(User).filter_by(name=f"{role}-user").one().id


def test_open_streams_are_capped_per_user_and_in_all(sqlite_url, tmp_path):
    lab = Lab(sqlite_url, tmp_path, events_max_per_user=2, events_max_concurrent=3, events_poll_s=0.05)
    slots = events.stream_slots(lab.app)
    held = [slots.take(_user_id(lab, "viewer")) for _ in range(2)]  # two tabs of the viewer's are open
    r = lab.get("/events", params={"timeout_s": 0.2})
    assert r.status_code == 429 and "FARDP_EVENTS_MAX_PER_USER" in r.json()["detail"], r.text
    assert lab.get("/events", params={"timeout_s": 0.2}, role="admin").status_code == 200  # another user's is not
    held.append(slots.take(_user_id(lab, "admin")))
    r = lab.get("/events", params={"timeout_s": 0.2}, role="annotator")
    assert r.status_code == 429 and "FARDP_EVENTS_MAX_CONCURRENT" in r.json()["detail"], r.text
    for release in held:
        release()
    assert lab.get("/events", params={"timeout_s": 0.2}).status_code == 200
    assert slots.running() == 0  # a stream that ended gave its slot back


STREAMS = 48  # more than the 40 threads of the pool that ordinary requests share


def test_health_stays_fast_with_many_streams_open_on_a_slow_database(sqlite_url, tmp_path, monkeypatch):
    lab = Lab(sqlite_url, tmp_path, events_poll_s=0.05, events_max_per_user=STREAMS + 2,
              events_max_concurrent=STREAMS + 2)
    poll = ChangeFeed.poll

    def slow_poll(self):  # a loaded machine: every read of the feed takes 0.3 s
        time.sleep(0.3)
        return poll(self)

    monkeypatch.setattr(ChangeFeed, "poll", slow_poll)
    headers = lab.h("viewer")

    async def run(url):
        opened = asyncio.Semaphore(0)
        limits = httpx.Limits(max_connections=STREAMS + 10, max_keepalive_connections=STREAMS + 10)
        async with httpx.AsyncClient(base_url=url, headers=headers, timeout=30, limits=limits) as client:
            async def hold():
                async with client.stream("GET", "/api/v1/events", params={"timeout_s": 60}) as r:
                    assert r.status_code == 200
                    opened.release()
                    async for _ in r.aiter_raw():
                        pass
            tasks = [asyncio.create_task(hold()) for _ in range(STREAMS)]
            for _ in range(STREAMS):
                await asyncio.wait_for(opened.acquire(), 60)
            await asyncio.sleep(1.0)  # every stream is polling now
            over = await client.get("/api/v1/events", params={"timeout_s": 1})
            times = []
            async with httpx.AsyncClient(base_url=url, timeout=30) as other:
                for _ in range(10):
                    t = time.perf_counter()
                    assert (await other.get("/api/v1/health")).status_code == 200
                    times.append(time.perf_counter() - t)
                    await asyncio.sleep(0.05)
            for task in tasks:
                task.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)
            return times, over

    with LiveServer(lab.app) as server:
        times, over = asyncio.run(run(server.url))
        deadline = time.monotonic() + 10
        while events.stream_slots(lab.app).running() and time.monotonic() < deadline:
            time.sleep(0.1)
    assert statistics.median(times) < 0.15, times  # a poll of 0.3 s would be in front of it otherwise
    assert over.status_code == 200  # STREAMS + 1 is within the cap set here
    assert events.stream_slots(lab.app).running() == 0  # the clients went away: every slot came back


def test_a_revoked_token_gets_no_event_before_its_next_periodic_check(db_url, tmp_path):
    lab = Lab(db_url, tmp_path, events_poll_s=0.05, events_auth_recheck_s=60)  # the periodic check is far off
    r = lab.post("/users", {"name": "watcher", "role": "viewer"}, role="admin")
    token, token_id = r.json()["token"], r.json()["token_id"]
    opened, done = threading.Event(), {}

    def revoke_then_store_a_trial():
        assert opened.wait(20), "the event stream never opened"
        time.sleep(0.3)
        assert lab.client.delete(f"/api/v1/tokens/{token_id}", headers=lab.h("admin")).status_code == 200
        done["stored"] = lab.post("/trials", trial()).status_code

    threading.Thread(target=revoke_then_store_a_trial).start()
    start = time.monotonic()
    with lab.client.stream("GET", "/api/v1/events", params={"token": token, "timeout_s": 20}) as resp:
        assert resp.status_code == 200
        opened.set()
        text = "".join(resp.iter_text())
    assert done.get("stored") == 201
    assert "event: trial" not in text, text  # the trial stored after the revocation never reached it
    assert "event: error" in text and "revoked" in text
    assert time.monotonic() - start < 10  # it ended at its first news, not at the re-check a minute on

