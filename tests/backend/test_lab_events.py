"""The change feed behind /events: a row committed late with an older timestamp still arrives, nothing
is sent twice, and a reconnecting client (Last-Event-ID) gets what changed while it was away."""
from __future__ import annotations

from datetime import timedelta

import pytest
from sqlalchemy import update

from backend.db import utcnow
from backend.events.feed import GRACE, ChangeFeed
from backend.jobs.models import Job
from lab_helpers import Lab, trial


@pytest.fixture
def lab(db_url, tmp_path):
    return Lab(db_url, tmp_path, events_poll_s=0.05)


def _job(lab) -> int:
    r = lab.post("/jobs", {"task": "dual_button_press", "stages": ["demos"]})
    assert r.status_code == 201, r.text
    return r.json()["id"]


def _touch(lab, job_id, when, **values):
    with lab.app.state.session_factory() as s:
        s.execute(update(Job).where(Job.id == job_id).values(updated_at=when, **values))
        s.commit()


def test_a_write_committed_after_a_newer_one_is_not_skipped(lab):
    a, b = _job(lab), _job(lab)
    feed = ChangeFeed.starting_now(lab.app.state.session_factory)
    assert feed.poll() == ([], [])  # what was there at the start is not news
    t = utcnow()
    _touch(lab, b, t, message="b moved")
    assert [e["id"] for e in feed.poll()[0]] == [b]
    # a's timestamp was taken before b's, but its write commits only now (a heartbeat thread that
    # waited on the database lock, say): a cursor of "updated_at > newest seen" would skip it for good
    _touch(lab, a, t - timedelta(seconds=1), status="succeeded")
    jobs, _ = feed.poll()
    assert [(e["id"], e["status"]) for e in jobs] == [(a, "succeeded")]
    assert feed.poll() == ([], [])  # and neither is sent again


def test_the_window_is_bounded(lab):
    a = _job(lab)
    feed = ChangeFeed.starting_now(lab.app.state.session_factory)
    _touch(lab, a, utcnow() + 2 * GRACE, message="far ahead")
    assert len(feed.poll()[0]) == 1
    assert feed.sent and all(v > feed.since_job - GRACE for v in feed.sent.values())


def test_a_reconnecting_stream_resumes_after_its_last_event(lab):
    job_id = _job(lab)
    params = {"token": lab.tokens["viewer"], "max_events": 1, "timeout_s": 20}
    resumed = {**params, "max_events": 2, "timeout_s": 2}
    with lab.client.stream("GET", "/api/v1/events", params=params) as r:
        lab.post(f"/jobs/{job_id}/cancel")
        text = "".join(r.iter_text())
    ids = [line[len("id: "):] for line in text.splitlines() if line.startswith("id: ")]
    assert len(ids) == 1 and "|" in ids[0]
    # while the client is away a trial is stored; its reconnect carries the last id it saw
    lab.post("/trials", trial())
    headers = {"Last-Event-ID": ids[0]}
    with lab.client.stream("GET", "/api/v1/events", params=resumed, headers=headers) as r:
        text = "".join(r.iter_text())
    events = [line[len("event: "):] for line in text.splitlines() if line.startswith("event: ")]
    assert events[-1] == "trial", text
    # at least once: a job row changed inside the feed's window may come again (a state, so harmless)
    assert set(events[:-1]) <= {"job"} and len(events) <= 2
    # without the header the same stream starts from now and would not have seen it
    with lab.client.stream("GET", "/api/v1/events", params={**params, "timeout_s": 0.5}) as r:
        assert "event:" not in "".join(r.iter_text())


def test_a_foreign_last_event_id_starts_from_now(lab):
    _job(lab)
    feed = ChangeFeed.resuming(lab.app.state.session_factory, "not-a-cursor")
    assert feed.poll() == ([], [])
    assert feed.cursor().endswith(f"|{feed.since_trial}")
