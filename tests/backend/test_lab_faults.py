"""Issue 23, faults: a diverged stage fails cleanly with valid JSON everywhere, non-finite overrides are
refused at submit, a poison trial does not block the robot's upload queue, a re-upload of a uid with other
content is a 409, and oversized raw trace reads are paged."""
from __future__ import annotations

import json

import pytest

from fardp import pipeline
from lab_helpers import Lab, trial
from lab_stages import DIVERGE_REF, DIVERGE_STAGE


@pytest.fixture
def lab(db_url, tmp_path):
    return Lab(db_url, tmp_path, events_poll_s=0.05, progress_flush_s=0.0)


@pytest.fixture
def diverge_stage():
    pipeline.STAGES.setdefault(DIVERGE_STAGE, DIVERGE_REF)
    yield DIVERGE_STAGE
    pipeline.STAGES.pop(DIVERGE_STAGE, None)


def _strict(text: str):
    """json.loads that refuses NaN/Infinity, as a browser's JSON.parse does."""
    def refuse(name):
        raise ValueError(f"not JSON: {name}")
    return json.loads(text, parse_constant=refuse)


# -- 12. a diverged training job --------------------------------------------------------------------------
def test_a_non_finite_loss_fails_the_job_cleanly(lab, diverge_stage):
    from backend.worker.runner import run_job_attempt

    r = lab.post("/jobs", {"task": "dual_button_press", "stages": [diverge_stage]})
    assert r.status_code == 201, r.text
    job_id = r.json()["id"]
    feed = {"token": lab.tokens["viewer"], "job_id": job_id, "timeout_s": 30, "max_events": 1}
    with lab.client.stream("GET", "/api/v1/events", params=feed) as stream:
        assert run_job_attempt(lab.settings, job_id, 1) == "failed"
        text = "".join(stream.iter_text())
    r = lab.get(f"/jobs/{job_id}")
    assert r.status_code == 200, r.text
    job = _strict(r.text)
    assert job["status"] == "failed" and "loss became non-finite at step 2" in job["message"], job["message"]
    assert job["stages"][0]["status"] == "failed"
    # the NaN the stage reported is stored and served as null, on SQLite and PostgreSQL alike
    first = job["metrics_history"][0]
    assert first["loss"] is None and first["grad_norm"] is None
    data = [line[len("data: "):] for line in text.splitlines() if line.startswith("data: ")]
    assert data and all(_strict(d) for d in data)


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "1e999", ".nan"])
def test_non_finite_overrides_are_refused_at_submit(lab, value):
    r = lab.post("/jobs", {"task": "dual_button_press", "overrides": [f"stage1.lr={value}"], "stages": ["stage1"]})
    assert r.status_code == 422, r.text
    # an old key (stage1.lr) is resolved to the one it stands for, which the message names
    assert r.json()["field"] == "overrides" and "stage1.optim.lr" in r.json()["detail"]
    assert lab.get("/jobs").json()["total"] == 0 and lab.dispatcher.sent == []


def test_run_loop_stops_at_the_first_non_finite_loss():
    import torch

    from fardp.training.config import OptimConfig
    from fardp.training.loop import NonFiniteLoss, make_state, run_loop

    model = torch.nn.Linear(2, 1)
    state = make_state(model, OptimConfig(steps=10, warmup_steps=0, threads=1),
                       params=[{"params": list(model.parameters())}])
    losses = iter([1.0, 0.5, float("nan"), 0.1])
    saved = []

    def loss_fn(st):
        return model(torch.ones(1, 2)).sum() * 0 + next(losses), {}

    with pytest.raises(NonFiniteLoss, match="loss became non-finite at step 3"):
        run_loop(state, state_cfg := OptimConfig(steps=10, warmup_steps=0, threads=1, ckpt_every=1), loss_fn,
                 lambda st: saved.append(st.step), show_progress=False)
    assert saved == [1, 2] and state.step == 2  # the NaN step never reached the weights or a checkpoint
    assert all(torch.isfinite(p).all() for p in model.parameters())


@pytest.mark.parametrize("stop", ["graceful", "cancel", "resumed"])
def test_run_loop_saves_its_current_step_on_a_graceful_stop_only(stop):
    """Point 16 in the loop itself: ``Stopping`` (a worker's warm shutdown) saves the steps done since the last
    periodic checkpoint, then lets the stop through; a plain cancel saves nothing; nor does a stop right after
    a resume, when nothing new was done."""
    import torch

    from fardp.training.config import OptimConfig
    from fardp.training.loop import make_state, run_loop

    model = torch.nn.Linear(2, 1)
    cfg = OptimConfig(steps=100, warmup_steps=0, threads=1, ckpt_every=10)
    state = make_state(model, cfg, params=[{"params": list(model.parameters())}])
    state.step = 20 if stop == "resumed" else 0
    stop_at = {"graceful": 13, "cancel": 13, "resumed": 20}[stop]
    saved = []
    hooks = pipeline.StageHooks(should_cancel=lambda: state.step >= stop_at, should_stop=lambda: stop != "cancel")

    def loss_fn(st):
        return (model(torch.ones(1, 2)) ** 2).sum(), {}

    with pytest.raises(pipeline.Stopping if stop != "cancel" else pipeline.Cancelled) as raised:
        run_loop(state, cfg, loss_fn, lambda st: saved.append(st.step), check_cancel=hooks.check_cancel,
                 show_progress=False)
    assert state.step == stop_at
    assert saved == {"graceful": [10, 13], "cancel": [10], "resumed": []}[stop], saved
    assert (type(raised.value) is pipeline.Stopping) == (stop != "cancel")


# -- 11. a poison trial in the robot's upload queue ---------------------------------------------------------
def _record(uid_tag: str, method: str = "fardp", nan_channel: bool = False, **kw):
    import numpy as np

    from fardp.records import Trace, TrialRecord

    t = np.arange(30) / 30.0
    traces = {"fz": Trace(t, np.sin(t))}
    if nan_channel:
        traces["sigma"] = Trace(t, np.where(t > 0.5, np.nan, 0.1))
    return TrialRecord(task="dual_button_press", method=method, outcome="success", source="real",
                       uid=f"{uid_tag}{'0' * (12 - len(uid_tag))}", traces=traces, **kw)


def test_a_poison_trial_does_not_block_the_upload_queue(sqlite_url, tmp_path):
    from lab_server import LiveServer

    from fardp.commands.deploy import _flush
    from fardp.robot.upload import TrialQueue
    from fardp.tracking import Client

    lab = Lab(sqlite_url, tmp_path / "lab")
    queue = TrialQueue(tmp_path / "trials")
    recs = [_record("good1"), _record("poison", method="no_such_method"), _record("nans", nan_channel=True),
            _record("nonjson", info={"calib": float("nan")}), _record("good2")]
    for i, rec in enumerate(recs):
        rec.save(queue.pending_dir, name=f"trial_{i}_{rec.uid}")
    (queue.pending_dir / "trial_9_damaged.json").write_text("{not json")
    said = []
    with LiveServer(lab.app) as srv:
        client = Client(srv.url, lab.tokens["annotator"], retries=0)
        _flush(queue, client, None, said.append)
        stored = {t["uid"]: t for t in client.trials(source="real", limit=50)["items"]}
    assert set(stored) == {recs[0].uid, recs[2].uid, recs[4].uid}  # the trials after the poison went up
    # one NaN policy with the worker's ingest: the channel with NaN samples is left out, and named
    assert stored[recs[2].uid]["info"]["dropped_channels"] == ["sigma"]
    assert not queue.pending()
    rejected = {p.stem for p in queue.rejected()}
    assert rejected == {f"trial_1_{recs[1].uid}", f"trial_3_{recs[3].uid}", "trial_9_damaged"}
    why = json.loads((queue.rejected_dir / f"trial_1_{recs[1].uid}.rejected.json").read_text())
    assert why["status"] == 422 and "method" in why["reason"]
    assert any("3 trial(s) refused for good" in line for line in said), said
    assert any("uploaded 3 trial(s)" in line for line in said), said


class FlakyLab:
    """A client whose lab answers 503 (or drops the connection) a few times before it stores a trial."""

    def __init__(self, failures: list[Exception]):
        self.failures = list(failures)
        self.calls = 0

    def upload_trial(self, record, experiment_id=None):
        self.calls += 1
        if self.failures:
            raise self.failures.pop(0)
        return {"created": True}


def test_transient_failures_are_retried_with_backoff_and_credentials_stop_the_flush(tmp_path):
    from fardp.robot.upload import TrialQueue
    from fardp.tracking.client import ClientError

    queue = TrialQueue(tmp_path / "trials")
    for tag in ("aaaa", "bbbb"):
        _record(tag).save(queue.pending_dir)
    sleeps = []
    flaky = FlakyLab([ClientError(503, "busy"), ConnectionResetError("reset")])
    res = queue.flush(flaky, retries=3, backoff_s=0.5, sleep=sleeps.append)
    assert len(res.uploaded) == 2 and not res.rejected and sleeps == [0.5, 1.0]
    # a lab that stays away: nothing moves, nothing is rejected
    for tag in ("cccc", "dddd"):
        _record(tag).save(queue.pending_dir)
    res = queue.flush(FlakyLab([ClientError(503, "down")] * 10), retries=2, backoff_s=0.1, sleep=sleeps.append)
    assert len(res.pending) == 2 and len(queue.pending()) == 2 and not queue.rejected()
    # a token the lab does not accept is not the trials' fault: they stay pending
    res = queue.flush(FlakyLab([ClientError(401, "invalid token")]), sleep=sleeps.append)
    assert len(queue.pending()) == 2 and not queue.rejected() and "401" in res.error


# -- 18. same uid, other content ----------------------------------------------------------------------------
def test_a_uid_comes_back_only_with_the_same_content(lab):
    import copy

    from lab_helpers import trace

    body = trial(info={"robot": "rizon4", "gain": 0.5})
    first = lab.post("/trials", body)
    assert first.status_code == 201
    tid = first.json()["trial"]["id"]
    again = lab.post("/trials", copy.deepcopy(body))  # a retried upload: the same content, a no-op
    assert again.status_code == 200 and again.json()["created"] is False and again.json()["trial"]["id"] == tid
    changed = copy.deepcopy(body)
    changed["outcome"], changed["failure_category"] = "failure", "timeout"
    changed["info"]["gain"] = 0.6
    changed["traces"][1] = trace("ch1", 90, seed=99)
    r = lab.post("/trials", changed)
    assert r.status_code == 409, r.text
    assert r.json()["differs"] == ["outcome", "failure_category", "info", "traces.ch1"]
    assert r.json()["field"] == "trial.uid" and r.json()["trial_id"] == tid
    # in bulk: all or nothing, so a new trial beside the conflicting one is not stored either
    fresh = trial()
    r = lab.post("/trials/bulk", {"trials": [fresh, changed]})
    assert r.status_code == 409 and r.json()["field"] == "trials[1].uid"
    assert lab.get("/trials").json()["total"] == 1
    stored = lab.get(f"/trials/{tid}").json()
    assert stored["outcome"] == "success" and stored["info"]["gain"] == 0.5  # nothing was overwritten


# -- 19. raw trace reads are bounded -------------------------------------------------------------------------
@pytest.mark.parametrize("uniform", [True, False])
def test_an_oversized_raw_read_is_refused_and_paged(db_url, tmp_path, uniform):
    import numpy as np

    from lab_helpers import b64

    lab = Lab(db_url, tmp_path, max_raw_points=1000)
    values = np.random.default_rng(0).normal(size=2500).astype("<f4")
    t = np.cumsum(np.full(2500, 0.01))
    big = {"channel": "force_z", "dtype": "f4", "values": b64(values, "<f4"),
           **({"rate_hz": 100.0, "t0": 0.01} if uniform else {"t": b64(t)})}
    small = {"channel": "sigma", "dtype": "f8", "values": b64(np.ones(10)), "rate_hz": 10.0}
    tid = lab.post("/trials", trial(traces=[big, small])).json()["trial"]["id"]
    r = lab.get(f"/trials/{tid}/traces/force_z?raw=true")
    assert r.status_code == 422 and r.json()["field"] == "raw" and "offset=" in r.json()["detail"]
    assert lab.get(f"/trials/{tid}/traces/force_z?raw=true&limit=1001").status_code == 422
    # pages of JSON, then of binary: together exactly the stored samples
    got_t, got_v, offset = [], [], 0
    while offset is not None:
        page = lab.get(f"/trials/{tid}/traces/force_z", params={"raw": "true", "offset": offset, "limit": 1000}).json()
        assert len(page["values"]) <= 1000 and page["offset"] == offset and page["n"] == 2500
        got_t += page["t"]
        got_v += page["values"]
        offset = page["next_offset"]
    np.testing.assert_array_equal(np.asarray(got_v, "<f4"), values)
    np.testing.assert_allclose(got_t, t, rtol=1e-12)
    r = lab.get(f"/trials/{tid}/traces/force_z", params={"raw": "true", "offset": 2000, "limit": 1000,
                                                         "encoding": "binary"})
    assert r.headers["content-type"] == "application/octet-stream"
    assert r.headers["x-trace-samples"] == "500" and r.headers["x-trace-next-offset"] == ""
    k = int(r.headers["x-trace-samples"])
    arr = np.frombuffer(r.content, "<f8")
    np.testing.assert_allclose(arr[:k], t[2000:], rtol=1e-12)
    np.testing.assert_array_equal(arr[k:].astype("<f4"), values[2000:])
    # the downsampled read is unaffected; several channels at once count together, and a repeat is read once
    assert len(lab.get(f"/trials/{tid}/traces/force_z?points=100").json()["values"]) <= 100
    multi = lab.get(f"/trials/{tid}/traces", params={"channels": "force_z,sigma,sigma", "raw": "true"})
    assert multi.status_code == 422 and multi.json()["field"] == "raw"
    both = lab.get(f"/trials/{tid}/traces", params={"channels": "sigma,sigma,force_z", "points": 50}).json()
    assert list(both) == ["sigma", "force_z"]
    assert list(lab.get(f"/trials/{tid}/traces", params={"channels": "sigma,sigma", "raw": "true"}).json()) == ["sigma"]


# -- 13. broker down at submit ---------------------------------------------------------------------------------
class DownBroker:
    """A broker that is down: each send takes ``delay`` seconds, then fails."""

    def __init__(self, delay: float = 0.0):
        self.delay = delay
        self.tries = 0

    def send(self, job_id, attempt):
        import time

        self.tries += 1
        time.sleep(self.delay)
        raise ConnectionRefusedError("[Errno 111] Connection refused")


def _dispatched_at(lab, job_id):
    from backend.jobs.models import Job

    with lab.app.state.session_factory() as s:
        return s.get(Job, job_id).dispatched_at


def test_a_job_submitted_while_the_broker_is_down_is_sent_again(db_url, tmp_path):
    from backend.jobs.dispatch import NullDispatcher, resend

    lab = Lab(db_url, tmp_path, dispatch_retry_s=0.0, resend_unclaimed_s=3600)
    lab.app.state.dispatcher = down = DownBroker()
    r = lab.post("/jobs", {"task": "dual_button_press", "stages": ["demos"]})
    assert r.status_code == 201  # the row is the source of truth: the job exists, queued
    job_id = r.json()["id"]
    job = lab.get(f"/jobs/{job_id}").json()
    assert job["status"] == "queued" and job["message"].startswith("waiting for broker") and down.tries == 1
    assert _dispatched_at(lab, job_id) is None
    # still down at the outbox pass: tried again, still waiting
    assert resend(lab.app.state.session_factory, lab.settings, down) == [] and down.tries == 2
    # the broker is back: the next pass sends it, once
    broker = NullDispatcher()
    assert resend(lab.app.state.session_factory, lab.settings, broker) == [job_id]
    assert broker.sent == [(job_id, 1)] and _dispatched_at(lab, job_id) is not None
    assert "sent to the broker again" in lab.get(f"/jobs/{job_id}").json()["message"]
    assert resend(lab.app.state.session_factory, lab.settings, broker) == []
    # a message the broker took but no worker ever claimed (lost with a SIGKILLed worker) goes again too
    lab.settings.resend_unclaimed_s = 0.0
    assert resend(lab.app.state.session_factory, lab.settings, broker) == [job_id]
    # a cancelled job is not sent
    lab.post(f"/jobs/{job_id}/cancel")
    assert resend(lab.app.state.session_factory, lab.settings, broker) == []


def test_a_slow_broker_does_not_block_the_event_loop(sqlite_url, tmp_path):
    import threading
    import time

    import httpx
    from lab_server import LiveServer

    lab = Lab(sqlite_url, tmp_path)
    delay = 5.0  # long beside the load's own stalls (up to 2 s seen under CI beside two trainings)
    lab.app.state.dispatcher = DownBroker(delay=delay)
    with LiveServer(lab.app) as srv:
        results = {}

        def submit():
            results["job"] = httpx.post(f"{srv.url}/api/v1/jobs", json={"task": "dual_button_press", "stages": ["demos"]},
                                        headers=lab.h("annotator"), timeout=30)

        t = threading.Thread(target=submit)
        t.start()
        time.sleep(0.3)  # the submit is inside its send now
        waits = []
        while t.is_alive():
            t0 = time.monotonic()
            assert httpx.get(f"{srv.url}/api/v1/health", timeout=10).status_code == 200
            waits.append(time.monotonic() - t0)
            time.sleep(0.05)
        t.join()
    assert results["job"].status_code == 201
    # A blocked loop holds every request for the rest of the send: one or two get through in 5 s. A free loop
    # answers dozens. The count and the median are the test, not the worst wait: under CI beside two
    # trainings, load alone has stalled single requests for 1.5 to 2 s.
    waits.sort()
    median = waits[len(waits) // 2]
    assert len(waits) >= 5 and median < delay / 5, (
        f"{len(waits)} requests answered during a {delay:.0f} s broker send, median wait {median:.2f} s")


# -- 17. orphan checkpoint temp files ---------------------------------------------------------------------
def test_a_resumed_attempt_removes_the_temp_files_a_killed_one_left(lab, tmp_path):
    import os
    import time

    from backend.worker.runner import JobRunner

    job_id = lab.post("/jobs", {"task": "dual_button_press", "stages": ["demos"]}).json()["id"]
    runner = JobRunner(lab.app.state.session_factory, lab.settings, job_id, 1)
    work = runner.workdir / "stage1"
    work.mkdir(parents=True)
    keep = [work / "stage1.pt", work / "DONE.json", work / "notes.tmp-1"]
    orphans = [work / ".stage1.pt.tmp-4242", runner.workdir / ".ckpt_5.json.tmp"]
    store_tmp = lab.settings.resolved_artifact_root / "tmp"
    store_tmp.mkdir(parents=True)
    old_part, fresh_part = store_tmp / "old.part", store_tmp / "fresh.part"
    for p in keep + orphans + [old_part, fresh_part]:
        p.write_bytes(b"x" * 10)
    os.utime(old_part, (time.time() - 7 * 3600,) * 2)
    assert runner.claim()
    assert all(p.exists() for p in keep) and not any(p.exists() for p in orphans)
    assert not old_part.exists() and fresh_part.exists()  # another worker may be copying the fresh one
    runner._maybe_flush(force=True)
    assert "removed 3 temporary file(s)" in lab.get(f"/jobs/{job_id}").json()["log_tail"]


# -- 15. a redelivered task takes over from a worker that is provably gone -------------------------------------
def _dead_pid() -> int:
    import subprocess
    import sys

    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_a_redelivery_takes_over_from_a_dead_worker_at_once(lab):
    import socket

    from backend.worker.runner import JobRunner

    job_id = lab.post("/jobs", {"task": "dual_button_press", "stages": ["demos"]}).json()["id"]
    first = JobRunner(lab.app.state.session_factory, lab.settings, job_id, 1)
    first.worker = f"{socket.gethostname()}:{_dead_pid()}"  # the pool process that was SIGKILLed
    assert first.claim()
    # Celery redelivers (job 1, attempt 1) at once; the heartbeat is fresh, so the reaper would wait 60 s
    again = JobRunner(lab.app.state.session_factory, lab.settings, job_id, 1)
    assert again.claim() and again.attempt == 2
    job = lab.get(f"/jobs/{job_id}").json()
    assert job["status"] == "running" and job["attempt"] == 2 and "took over from" in job["message"]
    assert first._update_job(message="zombie write") is False  # the old attempt can write nothing more


@pytest.mark.parametrize("who", ["alive", "other host"])
def test_no_take_over_while_the_worker_may_be_alive(lab, who):
    import os
    import socket

    from backend.worker.runner import JobRunner

    job_id = lab.post("/jobs", {"task": "dual_button_press", "stages": ["demos"]}).json()["id"]
    first = JobRunner(lab.app.state.session_factory, lab.settings, job_id, 1)
    first.worker = f"{socket.gethostname()}:{os.getpid()}" if who == "alive" else f"gpu-host-7:{_dead_pid()}"
    assert first.claim()
    assert not JobRunner(lab.app.state.session_factory, lab.settings, job_id, 1).claim()
    assert lab.get(f"/jobs/{job_id}").json()["attempt"] == 1


# -- 16. a graceful stop requeues the job, which resumes from its checkpoint ------------------------------------
def test_a_graceful_stop_requeues_and_the_next_attempt_resumes_from_a_checkpoint(lab, monkeypatch):
    import threading
    import time

    from backend.jobs.dispatch import NullDispatcher
    from backend.trials.models import Trial
    from backend.worker import stopflag
    from backend.worker.runner import JobRunner, run_job_attempt
    from lab_stages import REF, STAGE

    monkeypatch.setitem(pipeline.STAGES, STAGE, REF)
    monkeypatch.setenv("LAB_TEST_STEPS", "400")
    monkeypatch.setenv("LAB_TEST_SLEEP", "0.01")
    monkeypatch.setenv("LAB_TEST_CKPT_EVERY", "10")
    job_id = lab.post("/jobs", {"task": "dual_button_press", "stages": [STAGE]}).json()["id"]
    runner = JobRunner(lab.app.state.session_factory, lab.settings, job_id, 1)
    runner.dispatcher = sent = NullDispatcher()
    assert runner.claim()
    out = {}
    thread = threading.Thread(target=lambda: out.setdefault("result", runner.run()))
    thread.start()
    time.sleep(1.0)  # a few checkpoints in
    t0 = time.monotonic()
    flag = stopflag.request_stop(lab.settings)  # what Celery's warm shutdown does in the worker
    try:
        thread.join(30)
        stop_s = time.monotonic() - t0
    finally:
        flag.unlink()
    assert out["result"] == "requeued" and stop_s < 5, (out, stop_s)  # well inside a 15 s grace period
    job = lab.get(f"/jobs/{job_id}").json()
    assert job["status"] == "queued" and job["attempt"] == 2 and "resumes from its last checkpoint" in job["message"]
    assert job["stages"][0]["status"] == "pending" and sent.sent == [(job_id, 2)]
    assert run_job_attempt(lab.settings, job_id, 2) == "succeeded"
    job = lab.get(f"/jobs/{job_id}").json()
    assert job["status"] == "succeeded" and "resumed from step" in job["log_tail"]
    with lab.app.state.session_factory() as s:
        uids = [t.uid for t in s.query(Trial).filter(Trial.job_id == job_id)]
    assert len(uids) == len(set(uids)) == 40  # one trial per 10 steps, none lost, none twice
