"""Issue 43: the annotation history names as newest the verdict that counts, under concurrent writers too.

The interleaving that broke it on PostgreSQL: writer A inserts its annotation (id n), writer B inserts its own
(id n+1, with an earlier timestamp: times are taken in Python before the write), sets the trial's effective
outcome and commits; then A sets the effective outcome to its own and commits. The history (by id) then named
B's verdict while A's counted. The interleaving is replayed here on one connection: B's writes are issued right
after A's INSERT, as B's committed transaction would appear to A."""
from __future__ import annotations

from datetime import timedelta

import pytest
from sqlalchemy import event, text

from backend.annotations.models import Annotation
from backend.db import utcnow
from lab_helpers import Lab, trial


@pytest.fixture
def lab(db_url, tmp_path):
    return Lab(db_url, tmp_path)


def test_the_newest_in_the_history_is_the_one_that_counts_under_interleaved_writers(lab):
    tid = lab.post("/trials", trial(source="real", outcome="failure")).json()["trial"]["id"]
    assert lab.post(f"/trials/{tid}/annotations", {"outcome": "failure", "failure_category": "timeout"}).status_code == 201

    done = []

    def writer_b_commits_in_between(mapper, connection, target):
        if done:
            return
        done.append(True)
        # B's row: a higher id than A's, and a timestamp an hour older
        connection.execute(text("INSERT INTO annotations (trial_id, user_id, created_at, outcome, failure_category, "
                                "lane, note) VALUES (:t, NULL, :c, 'failure', 'lost_contact', 'left', 'B')"),
                           {"t": target.trial_id, "c": utcnow() - timedelta(hours=1)})
        connection.execute(text("UPDATE trials SET eff_outcome = 'failure', eff_failure_category = 'lost_contact', "
                                "eff_lane = 'left', annotation_count = annotation_count + 1 WHERE id = :t"),
                           {"t": target.trial_id})

    event.listen(Annotation, "after_insert", writer_b_commits_in_between)
    try:
        r = lab.post(f"/trials/{tid}/annotations", {"outcome": "success", "note": "A"})  # writer A
    finally:
        event.remove(Annotation, "after_insert", writer_b_commits_in_between)
    assert r.status_code == 201 and done, r.text

    history = lab.get(f"/trials/{tid}/annotations").json()
    assert [a["note"] for a in history] == ["B", "A", ""]  # by id, newest first, whatever the timestamps say
    assert history[0]["created_at"] < history[1]["created_at"]  # the out-of-order timestamps
    t = lab.get(f"/trials/{tid}").json()
    newest = history[0]
    assert (t["eff_outcome"], t["eff_failure_category"], t["eff_lane"]) == \
        (newest["outcome"], newest["failure_category"], newest["lane"])
    assert t["annotation_count"] == len(history) == 3
    # and the results count what the history names as newest
    assert lab.get("/trials", params={"outcome": "failure"}).json()["total"] == 1
