"""The API on SQLite and (in CI) PostgreSQL: jobs, trials, traces, annotations, results, auth."""
from __future__ import annotations

import numpy as np
import pytest

from lab_helpers import Lab, b64, trace, trial


@pytest.fixture
def lab(db_url, tmp_path):
    return Lab(db_url, tmp_path)


def test_meta_vocabulary(lab):
    meta = lab.get("/meta").json()
    assert "dual_button_press" in meta["tasks"] and "fardp" in meta["methods"] and "tiny" in meta["presets"]
    assert meta["stages"][0] == "demos" and "left" in meta["lanes"]


def test_health_and_openapi(lab):
    assert lab.client.get("/api/v1/health").json() == {"status": "ok"}
    paths = lab.client.get("/api/v1/openapi.json").json()["paths"]
    assert "/api/v1/jobs" in paths and "/api/v1/trials/{trial_id}/traces/{channel}" in paths


def test_job_create_list_get_cancel_retry(lab):
    r = lab.post("/jobs", {"task": "dual_button_press", "method": "fardp", "preset": "tiny",
                           "overrides": ["demos.episodes=2"], "stages": ["demos", "stage1"]})
    assert r.status_code == 201, r.text
    job = r.json()
    assert job["status"] == "queued" and [s["name"] for s in job["stages"]] == ["demos", "stage1"]
    assert job["config"]["demos"]["episodes"] == 2  # the resolved config is stored verbatim
    assert lab.dispatcher.sent == [(job["id"], 1)]  # enqueued after the commit
    assert lab.get(f"/jobs?status=queued").json()["total"] == 1
    assert lab.get(f"/jobs?status=running").json()["total"] == 0
    r = lab.post(f"/jobs/{job['id']}/cancel")
    assert r.json()["status"] == "cancelled"
    assert lab.post(f"/jobs/{job['id']}/cancel").status_code == 409
    r = lab.post(f"/jobs/{job['id']}/retry")
    assert r.json()["status"] == "queued" and r.json()["attempt"] == 2
    assert lab.dispatcher.sent[-1] == (job["id"], 2)
    assert lab.get("/jobs/999999").status_code == 404


@pytest.mark.parametrize("body,field", [
    ({"task": "juggle"}, "task"),
    ({"task": "dual_button_press", "method": "nope"}, "method"),
    ({"task": "dual_button_press", "preset": "huge"}, "preset"),
    ({"task": "dual_button_press", "overrides": ["demos.episodez=3"]}, "demos.episodez"),
    ({"task": "dual_button_press", "overrides": ["demos.episodes=many"]}, "demos.episodes"),
    ({"task": "dual_button_press", "stages": ["stage1", "demos"]}, "stages"),
    ({"task": "dual_button_press", "stages": ["train_forever"]}, "stages[0]"),
    ({"task": "dual_button_press", "experiment_id": 12345}, "experiment_id"),
])
def test_job_bad_input(lab, body, field):
    r = lab.post("/jobs", body)
    assert r.status_code == 422, r.text
    assert field in r.json()["detail"]
    assert lab.get("/jobs").json()["total"] == 0 and lab.dispatcher.sent == []


def test_trial_upload_idempotent_and_trace_reads(lab):
    exp = lab.post("/experiments", {"name": "ablation"}).json()
    body = trial(channels=3, n=900, experiment_id=exp["id"])
    r = lab.post("/trials", body)
    assert r.status_code == 201 and r.json()["created"] is True
    tid = r.json()["trial"]["id"]
    again = lab.post("/trials", body)  # a retried upload never duplicates
    assert again.status_code == 200 and again.json()["created"] is False and again.json()["trial"]["id"] == tid
    assert lab.get("/trials").json()["total"] == 1
    detail = lab.get(f"/trials/{tid}").json()
    assert [c["channel"] for c in detail["channels"]] == ["ch0", "ch1", "ch2"]
    raw = lab.get(f"/trials/{tid}/traces/ch1?raw=true").json()
    expected = np.random.default_rng(1).normal(size=900)
    assert raw["n"] == 900 and not raw["downsampled"]
    np.testing.assert_array_equal(raw["values"], expected)
    np.testing.assert_allclose(raw["t"][:3], [0, 1 / 30, 2 / 30])
    small = lab.get(f"/trials/{tid}/traces/ch1?points=100").json()
    assert small["downsampled"] and len(small["values"]) <= 100
    assert max(small["values"]) == expected.max() and min(small["values"]) == expected.min()
    b = lab.get(f"/trials/{tid}/traces/ch1?raw=true&encoding=base64").json()
    assert b["encoding"] == "base64-f8"
    assert lab.get(f"/trials/{tid}/traces/nope").status_code == 404
    both = lab.get(f"/trials/{tid}/traces?channels=ch0,ch2&points=50").json()
    assert set(both) == {"ch0", "ch2"} and all(len(c["values"]) <= 50 for c in both.values())
    assert lab.get(f"/trials/{tid}/traces?channels=ch0,zz").status_code == 404
    assert lab.get(f"/trials/by-uid/{body['uid']}").json()["id"] == tid


def test_bulk_upload_is_all_or_nothing(lab):
    good = [trial() for _ in range(3)]
    bad = trial()
    bad["traces"][1]["values"] = b64([1.0, float("nan"), 2.0])
    bad["traces"][1]["rate_hz"] = 10
    r = lab.post("/trials/bulk", {"trials": good + [bad]})
    assert r.status_code == 422
    assert "trials[3].traces[1].values" in r.json()["detail"] and "NaN" in r.json()["detail"]
    assert lab.get("/trials").json()["total"] == 0
    r = lab.post("/trials/bulk", {"trials": good})
    assert r.status_code == 201 and r.json()["created"] == 3
    r = lab.post("/trials/bulk", {"trials": good + [trial()]})
    assert r.json() == {**r.json(), "created": 1, "existing": 3}


def _bad(mutate):
    body = trial(channels=2, n=10)
    mutate(body)
    return body


@pytest.mark.parametrize("mutate,field,status", [
    (lambda b: b["traces"][0].update(values="%%%not-base64"), "trial.traces[0].values", 422),
    (lambda b: b["traces"][0].update(values=b64([1.0, 2.0, 3.0])[:-4] + "AA=="), "trial.traces[0].values", 422),
    (lambda b: b["traces"][1].update(values=[1.0, float("inf")], rate_hz=30), "trial.traces[1].values", 422),
    (lambda b: b["traces"][0].update(t=b64(np.arange(9) / 30.0), rate_hz=None), "trial.traces[0].t", 422),
    (lambda b: b["traces"][0].update(rate_hz=None), "trial.traces[0].t", 422),
    (lambda b: b["traces"][1].update(channel="ch0"), "trial.traces[1].channel", 422),
    (lambda b: b.update(task="juggle"), "trial.task", 422),
    (lambda b: b.update(method="mystery"), "trial.method", 422),
    (lambda b: b.update(lane="upside_down"), "trial.lane", 422),
    (lambda b: b.update(outcome="meh"), "trial.outcome", 422),
    (lambda b: b.update(failure_category="timeout"), "trial.failure_category", 422),
    (lambda b: b["traces"][0].pop("values"), "traces", 422),
    (lambda b: b.update(job_id=424242), "trial.job_id", 422),
    (lambda b: b.update(experiment_id=424242), "trial.experiment_id", 422),
])
def test_trial_bad_input(lab, mutate, field, status):
    r = lab.post("/trials", _bad(mutate))
    assert r.status_code == status, r.text
    assert field in r.json()["detail"] or field in r.json().get("field", ""), r.json()
    assert lab.get("/trials").json()["total"] == 0


def test_payload_above_limit_is_413(db_url, tmp_path):
    lab = Lab(db_url, tmp_path, max_request_bytes=50_000)
    r = lab.post("/trials", trial(channels=4, n=2000))
    assert r.status_code == 413 and "limit" in r.json()["detail"]
    import json

    body = json.dumps(trial(channels=4, n=2000)).encode()
    chunks = (body[i:i + 8192] for i in range(0, len(body), 8192))  # no Content-Length: counted as it streams
    r = lab.client.post("/api/v1/trials", content=chunks,
                        headers={**lab.h("annotator"), "content-type": "application/json"})
    assert r.status_code == 413 and "limit" in r.json()["detail"]
    assert lab.get("/trials").json()["total"] == 0
    small = json.dumps(trial(channels=2, n=100)).encode()
    r = lab.client.post("/api/v1/trials", content=(small[i:i + 1000] for i in range(0, len(small), 1000)),
                        headers={**lab.h("annotator"), "content-type": "application/json"})
    assert r.status_code == 201, r.text


def test_auth_roles(lab):
    assert lab.client.get("/api/v1/trials").status_code == 401
    assert lab.client.get("/api/v1/trials", headers={"Authorization": "Bearer wrong"}).status_code == 401
    assert lab.get("/trials", role="viewer").status_code == 200
    r = lab.post("/trials", trial(), role="viewer")
    assert r.status_code == 403 and "annotator" in r.json()["detail"]
    assert lab.post("/jobs", {"task": "dual_button_press"}, role="viewer").status_code == 403
    assert lab.post("/users", {"name": "x", "role": "viewer"}, role="annotator").status_code == 403
    r = lab.post("/users", {"name": "robot", "role": "annotator"}, role="admin")
    assert r.status_code == 201
    token, token_id = r.json()["token"], r.json()["token_id"]
    me = lab.client.get("/api/v1/me", headers={"Authorization": f"Bearer {token}"}).json()
    assert me["name"] == "robot" and me["role"] == "annotator"
    assert lab.client.get("/api/v1/me", params={"token": token}).status_code == 200  # EventSource style
    assert lab.client.delete(f"/api/v1/tokens/{token_id}", headers=lab.h("admin")).status_code == 200
    assert lab.client.get("/api/v1/me", headers={"Authorization": f"Bearer {token}"}).status_code == 401
    assert lab.post("/users", {"name": "robot", "role": "viewer"}, role="admin").status_code == 409
    r = lab.post("/users", {"name": "y", "role": "god"}, role="admin")
    assert r.status_code == 422 and "role" in r.json()["detail"]


def test_annotation_history_newest_counts_and_queue(lab):
    real = lab.post("/trials", trial(source="real", outcome="failure")).json()["trial"]["id"]
    lab.post("/trials", trial(source="real"))
    lab.post("/trials", trial(source="sim"))
    q = lab.get("/annotations/queue").json()
    assert q["total"] == 2 and q["items"][0]["id"] == real
    r = lab.post(f"/trials/{real}/annotations", {"outcome": "failure", "failure_category": "lost_contact",
                                                 "lane": "left", "note": "slipped"})
    assert r.status_code == 201 and r.json()["user_name"] == "annotator-user"
    r = lab.post(f"/trials/{real}/annotations", {"outcome": "success", "lane": "middle_left"}, role="admin")
    assert r.status_code == 201
    hist = lab.get(f"/trials/{real}/annotations").json()
    assert [a["outcome"] for a in hist] == ["success", "failure"]  # newest first, nothing overwritten
    t = lab.get(f"/trials/{real}").json()
    assert t["outcome"] == "failure" and t["eff_outcome"] == "success" and t["eff_lane"] == "middle_left"
    assert t["annotation_count"] == 2
    assert lab.get("/annotations/queue").json()["total"] == 1
    r = lab.post(f"/trials/{real}/annotations", {"outcome": "success", "failure_category": "timeout"})
    assert r.status_code == 422 and "failure_category" in r.json()["detail"]
    assert lab.post(f"/trials/{real}/annotations", {"outcome": "success"}, role="viewer").status_code == 403
    assert lab.post("/trials/999999/annotations", {"outcome": "success"}).status_code == 404
    assert len(lab.get(f"/trials/{real}/annotations").json()) == 2


def test_overriding_a_simulator_judged_outcome_needs_confirmation(lab):
    sim = lab.post("/trials", trial(source="sim", outcome="success")).json()["trial"]["id"]
    rehearsal = lab.post("/trials", trial(source="rehearsal", outcome="failure")).json()["trial"]["id"]
    for tid, other in ((sim, "failure"), (rehearsal, "success")):
        body = {"outcome": other, "failure_category": "timeout" if other == "failure" else None}
        r = lab.post(f"/trials/{tid}/annotations", body)
        assert r.status_code == 409 and r.json()["field"] == "confirm_override", r.text
        assert lab.get(f"/trials/{tid}/annotations").json() == []
        assert lab.post(f"/trials/{tid}/annotations", {**body, "confirm_override": True}).status_code == 201
        assert lab.get(f"/trials/{tid}").json()["eff_outcome"] == other
    # agreeing with the simulator (adding a lane, say) needs no confirmation; rehearsals never wait in the queue
    assert lab.post(f"/trials/{sim}/annotations", {"outcome": "success", "lane": "left"}).status_code == 201
    assert lab.get("/annotations/queue").json()["total"] == 0
    assert lab.get("/trials?source=rehearsal").json()["total"] == 1


def test_results_summary(lab):
    # fardp 18/20 vs dp 10/20 on the button task: Wilson and Fisher against known values
    for i in range(20):
        lab.post("/trials", trial(method="fardp", outcome="success" if i < 18 else "failure",
                                  lane=["left", "right"][i % 2], channels=0))
    s = lab.get("/results/summary").json()
    (r,) = s["rates"]
    assert (r["k"], r["n"]) == (18, 20)
    assert r["ci_low"] == pytest.approx(0.6990, abs=1e-4) and r["ci_high"] == pytest.approx(0.9721, abs=1e-4)
    assert r["lanes"] == {"left": 10, "right": 10} and r["failures"] == {"timeout": 2}
    # the newest annotation overrides the automatic outcome; annotated_only filters
    tid = lab.get("/trials?outcome=failure").json()["items"][0]["id"]
    lab.post(f"/trials/{tid}/annotations", {"outcome": "success", "lane": "left", "confirm_override": True})
    s = lab.get("/results/summary").json()["rates"][0]
    assert (s["k"], s["n"]) == (19, 20)
    s = lab.get("/results/summary?annotated_only=true").json()["rates"][0]
    assert (s["k"], s["n"]) == (1, 1)
    assert lab.get("/results/summary?source=real").json()["rates"] == []


def test_results_pairwise_fisher(lab, monkeypatch):
    from fardp.policies import registry

    monkeypatch.setitem(registry.METHODS, "dp", registry.METHODS["fardp"])
    for method, k in (("fardp", 18), ("dp", 10)):
        body = [trial(method=method, outcome="success" if i < k else "failure", channels=0) for i in range(20)]
        assert lab.post("/trials/bulk", {"trials": body}).status_code == 201
    s = lab.get("/results/summary").json()
    (p,) = s["pairwise"]
    assert {p["row_a"], p["row_b"]} == {"fardp", "dp"}
    assert p["p_value"] == pytest.approx(0.0138141, abs=1e-6)  # Fisher exact, [[18, 2], [10, 10]]


def test_experiments_and_pagination(lab):
    for i in range(7):
        assert lab.post("/experiments", {"name": f"e{i}"}).status_code == 201
    assert lab.post("/experiments", {"name": "e1"}).status_code == 409
    page = lab.get("/experiments?limit=3&offset=3").json()
    assert page["total"] == 7 and len(page["items"]) == 3
    r = lab.get("/experiments?limit=100000")
    assert r.status_code == 422 and "limit" in r.json()["detail"]


def test_sse_streams_job_and_trial_events(lab):
    import json

    job = lab.post("/jobs", {"task": "dual_button_press", "stages": ["demos"]}).json()
    params = {"token": lab.tokens["viewer"], "max_events": 2, "timeout_s": 20}
    with lab.client.stream("GET", "/api/v1/events", params=params) as r:
        assert r.status_code == 200
        lab.post("/trials", trial())
        lab.post(f"/jobs/{job['id']}/cancel")
        text = "".join(r.iter_text())
    events = [line[len("event: "):] for line in text.splitlines() if line.startswith("event: ")]
    assert "trial" in events and "job" in events
    data = [json.loads(line[6:]) for line in text.splitlines() if line.startswith("data: ")]
    assert any(d.get("status") == "cancelled" for d in data)


def test_reaper_requeues_stale_running_jobs_and_respects_cancel(lab):
    from datetime import timedelta

    from backend.db import utcnow
    from backend.jobs.models import Job
    from backend.worker.reaper import reap

    ids = [lab.post("/jobs", {"task": "dual_button_press", "stages": ["demos"]}).json()["id"] for _ in range(3)]
    with lab.app.state.session_factory() as s:
        for job_id, beat in zip(ids, (600, 600, 1)):
            job = s.get(Job, job_id)
            job.status, job.worker, job.heartbeat_at = "running", "gone:1", utcnow() - timedelta(seconds=beat)
        s.get(Job, ids[1]).cancel_requested = True
        s.commit()
    lab.dispatcher.sent.clear()
    touched = reap(lab.app.state.session_factory, lab.settings, lab.dispatcher)
    assert sorted(touched) == [(ids[0], "queued"), (ids[1], "cancelled")]  # ids[2] is still beating
    assert lab.dispatcher.sent == [(ids[0], 2)]
    assert lab.get(f"/jobs/{ids[0]}").json()["attempt"] == 2
    assert reap(lab.app.state.session_factory, lab.settings, lab.dispatcher) == []


def test_concurrent_upload_of_one_uid_stores_it_once(lab):
    from concurrent.futures import ThreadPoolExecutor

    body = trial(channels=5, n=900)
    with ThreadPoolExecutor(4) as pool:
        results = list(pool.map(lambda _: lab.post("/trials", body), range(8)))
    assert sorted(r.status_code for r in results) == [200] * 7 + [201], [r.text for r in results]
    assert len({r.json()["trial"]["id"] for r in results}) == 1
    assert lab.get("/trials").json()["total"] == 1


def test_eval_records_from_workers_drop_non_finite_channels(lab):
    import numpy as np

    from backend.trials import service
    from fardp.records import Trace, TrialRecord

    t = np.arange(10) / 30.0
    rec = TrialRecord(task="dual_box_flip", method="fardp", outcome="failure", failure_category="timeout",
                      traces={"force_z": Trace(t, np.ones(10)), "sigma": Trace(t, np.full(10, np.nan))})
    with lab.app.state.session_factory() as s:
        trial_row, created = service.ingest_record(s, rec, None, None)
        s.commit()
        again = service.ingest_record(s, rec, None, None)[1]  # a resumed eval reports it again
    assert created and not again
    detail = lab.get(f"/trials/{trial_row.id}").json()
    assert [c["channel"] for c in detail["channels"]] == ["force_z"]
    assert detail["info"]["dropped_channels"] == ["sigma"]


def test_results_date_and_experiment_filters(lab):
    exp = lab.post("/experiments", {"name": "dated"}).json()["id"]
    lab.post("/trials/bulk", {"trials": [trial(experiment_id=exp, channels=0) for _ in range(3)]
                              + [trial(channels=0)]})
    assert lab.get("/results/summary").json()["trials"] == 4
    assert lab.get(f"/results/summary?experiment_id={exp}").json()["rates"][0]["n"] == 3
    assert lab.get("/results/summary?since=2100-01-01T00:00:00Z").json()["trials"] == 0
    assert lab.get("/results/summary?until=2100-01-01T00:00:00Z").json()["trials"] == 4
    r = lab.get("/results/summary?since=yesterday")
    assert r.status_code == 422 and "since" in r.json()["detail"]
