"""The job machinery through a real Celery worker process: on the embedded ``sqla+sqlite`` broker
and (in CI, ``FARDP_TEST_REDIS_URL``) on Redis. Uses the stand-in stage from ``lab_stages``."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest
from sqlalchemy import select

from backend.artifacts.models import Checkpoint
from backend.artifacts.store import sha256_of
from backend.jobs.dispatch import Dispatcher
from backend.trials.models import Trial
from backend.worker.reaper import reap
from fardp import pipeline
from lab_helpers import Lab
from lab_stages import REF, STAGE

from lab_env import NO_REDIS, REDIS_URL

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
# keep_checkpoints=0: these tests look at every periodic checkpoint's registration and lineage chain (retention
# has its own test, test_lab_retention.py)
FAST = dict(heartbeat_interval_s=0.3, heartbeat_timeout_s=2.0, progress_flush_s=0.1, events_poll_s=0.1,
            keep_checkpoints=0)


class Worker:
    """One ``celery worker --pool=solo`` process with the lab's settings in its environment."""

    def __init__(self, lab: Lab, log: Path, **env):
        s = lab.settings
        self.env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{HERE}",
                    "FARDP_DATA_DIR": str(s.data_dir), "FARDP_DATABASE_URL": s.resolved_database_url,
                    "FARDP_BROKER_URL": s.resolved_broker_url, "FARDP_QUEUE": s.queue,
                    "FARDP_HEARTBEAT_INTERVAL_S": str(s.heartbeat_interval_s),
                    "FARDP_PROGRESS_FLUSH_S": str(s.progress_flush_s),
                    "FARDP_KEEP_CHECKPOINTS": str(s.keep_checkpoints), **env}
        self.log = open(log, "ab")
        self.proc = subprocess.Popen([sys.executable, str(HERE / "lab_worker.py")], env=self.env, cwd=ROOT,
                                     stdout=self.log, stderr=subprocess.STDOUT, start_new_session=True)

    def kill(self):
        os.killpg(self.proc.pid, signal.SIGKILL)
        self.proc.wait(10)

    def stop(self):
        if self.proc.poll() is None:
            self.kill()  # the test is over; a graceful Celery shutdown only costs seconds here
        self.log.close()


@pytest.fixture(params=["sqla", "redis"])
def broker(request, tmp_path):
    if request.param == "redis":
        if not REDIS_URL:
            pytest.skip(NO_REDIS)
        return REDIS_URL
    return f"sqla+sqlite:///{tmp_path / 'broker.sqlite'}"


@pytest.fixture
def queue(broker):
    """A queue of the test's own, so that no test sees another's messages; removed from Redis after."""
    name = f"test-{uuid.uuid4().hex[:8]}"
    yield name
    if broker.startswith("redis"):
        import redis

        client = redis.Redis.from_url(broker)
        keys = list(client.scan_iter(match=f"*{name}*"))  # the queue and kombu's bindings for it
        if keys:
            client.delete(*keys)
        client.close()


@pytest.fixture
def lab(sqlite_url, tmp_path, broker, queue, monkeypatch):
    monkeypatch.setitem(pipeline.STAGES, STAGE, REF)
    lab = Lab(sqlite_url, tmp_path, broker_url=broker, queue=queue, **FAST)
    lab.dispatcher_real = Dispatcher(lab.settings)
    lab.app.state.dispatcher = lab.dispatcher_real
    return lab


@pytest.fixture
def workers(lab, tmp_path):
    started: list[Worker] = []

    def start(**env) -> Worker:
        w = Worker(lab, tmp_path / "worker.log", **env)
        started.append(w)
        return w

    yield start
    for w in started:
        w.stop()


def wait_for(lab: Lab, job_id: int, pred, timeout: float = 90.0, what: str = "") -> dict:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        job = lab.get(f"/jobs/{job_id}").json()
        if pred(job):
            return job
        time.sleep(0.2)
    log = (Path(lab.settings.data_dir) / "worker.log")
    raise AssertionError(f"timed out waiting for {what}: {json.dumps(job)[:1500]}\n"
                         f"{log.read_text()[-3000:] if log.exists() else ''}")


def submit(lab: Lab) -> int:
    r = lab.post("/jobs", {"task": "dual_button_press", "stages": [STAGE]})
    assert r.status_code == 201, r.text
    return r.json()["id"]


def _checkpoints_are_whole(lab: Lab, job_id: int, stand_in: bool = True) -> list[Checkpoint]:
    """Every registered checkpoint is in the store, complete (size, sha256; the stand-in stage's
    JSON checkpoints also parse)."""
    with lab.app.state.session_factory() as s:
        rows = list(s.scalars(select(Checkpoint).where(Checkpoint.job_id == job_id)))
    for row in rows:
        path = lab.settings.resolved_artifact_root / row.path
        assert path.exists() and sha256_of(path) == row.sha256 and path.stat().st_size == row.size_bytes
        if stand_in:
            json.loads(path.read_text())
    return rows


def test_job_runs_to_success(lab, workers):
    workers(LAB_TEST_STEPS="20")
    job_id = submit(lab)
    job = wait_for(lab, job_id, lambda j: j["status"] in ("succeeded", "failed", "lost"), what="success")
    assert job["status"] == "succeeded", job
    assert job["progress"] == 1.0 and job["stages"][0]["status"] == "succeeded"
    assert job["metrics"]["step"] == 20 and len(job["metrics_history"]) == 20
    rows = _checkpoints_are_whole(lab, job_id)
    assert [r.meta["step"] for r in rows] == [5, 10, 15, 20]
    assert rows[1].parent_id == rows[0].id and rows[0].stage == STAGE  # lineage
    assert lab.get(f"/checkpoints?job_id={job_id}&stage={STAGE}").json()["total"] == 4
    cps = lab.get(f"/jobs/{job_id}/checkpoints").json()
    assert len(cps) == 4 and lab.client.get(f"/api/v1/checkpoints/{cps[0]['id']}/file",
                                            headers=lab.h()).status_code == 200
    trials = lab.get(f"/trials?job_id={job_id}").json()
    assert trials["total"] == 4
    trace = lab.get(f"/trials/{trials['items'][0]['id']}/traces/force_z?raw=true").json()
    assert trace["n"] == 30


def test_cancel_running_job_and_failure(lab, workers):
    workers(LAB_TEST_STEPS="400", LAB_TEST_SLEEP="0.05")
    job_id = submit(lab)
    wait_for(lab, job_id, lambda j: j["status"] == "running" and j["progress"] > 0, what="running")
    assert lab.post(f"/jobs/{job_id}/cancel").json()["cancel_requested"] is True
    job = wait_for(lab, job_id, lambda j: j["status"] != "running", what="cancelled")
    assert job["status"] == "cancelled" and job["stages"][0]["status"] == "cancelled"
    assert job["progress"] < 1.0


def test_failing_stage_marks_job_failed(lab, workers):
    workers(LAB_TEST_STEPS="12", LAB_TEST_FAIL_AT="7")
    job_id = submit(lab)
    job = wait_for(lab, job_id, lambda j: j["status"] not in ("queued", "running"), what="failure")
    assert job["status"] == "failed" and "boom at step 7" in job["error"]
    assert lab.get(f"/jobs/{job_id}").json()["stages"][0]["status"] == "failed"


def test_sigkill_mid_stage_is_requeued_and_finishes(lab, workers):
    first = workers(LAB_TEST_STEPS="60", LAB_TEST_SLEEP="0.08")
    job_id = submit(lab)
    wait_for(lab, job_id, lambda j: j["metrics"].get("step", 0) >= 17, what="a few checkpoints")
    first.kill()  # mid-stage, possibly mid-checkpoint
    with lab.app.state.session_factory() as s:
        trials_before = set(s.scalars(select(Trial.uid).where(Trial.job_id == job_id)))
    before = _checkpoints_are_whole(lab, job_id)
    assert len(before) >= 3 and len(trials_before) >= 3
    time.sleep(lab.settings.heartbeat_timeout_s + 0.5)
    assert reap(lab.app.state.session_factory, lab.settings, lab.dispatcher_real) == [(job_id, "queued")]
    job = lab.get(f"/jobs/{job_id}").json()
    assert job["status"] == "queued" and job["attempt"] == 2
    workers(LAB_TEST_STEPS="60", LAB_TEST_SLEEP="0.02")
    job = wait_for(lab, job_id, lambda j: j["status"] in ("succeeded", "failed", "lost"), what="resumed job")
    assert job["status"] == "succeeded", job
    assert "resumed from step" in lab.get(f"/jobs/{job_id}").json()["log_tail"]
    after = _checkpoints_are_whole(lab, job_id)
    assert {r.id for r in before} <= {r.id for r in after}  # nothing stored was lost
    assert sorted(r.meta["step"] for r in after) == list(range(5, 61, 5))  # no duplicates either
    with lab.app.state.session_factory() as s:
        trials_after = set(s.scalars(select(Trial.uid).where(Trial.job_id == job_id)))
    assert trials_before <= trials_after and len(trials_after) == 12
    assert all(not r.path.startswith("tmp") for r in after)  # a copy cut short stays a .part, unregistered


def test_reaper_marks_lost_after_last_attempt(lab, workers):
    lab.settings.max_attempts = 1
    w = workers(LAB_TEST_STEPS="200", LAB_TEST_SLEEP="0.05")
    job_id = submit(lab)
    wait_for(lab, job_id, lambda j: j["status"] == "running", what="running")
    w.kill()
    time.sleep(lab.settings.heartbeat_timeout_s + 0.5)
    assert reap(lab.app.state.session_factory, lab.settings, lab.dispatcher_real) == [(job_id, "lost")]
    job = lab.get(f"/jobs/{job_id}").json()
    assert job["status"] == "lost" and "stopped heartbeating" in job["message"]
    assert lab.post(f"/jobs/{job_id}/retry").json()["status"] == "queued"



def _outbox_pass(lab: Lab, job_id: int) -> None:
    """What the API's reaper does every 15 s: send the queued jobs the broker does not hold. A stopping worker
    sends its requeued job at once, but its own consumer may take that message back while it drains; it then
    acks it and marks the job unsent (backend/worker/tasks.py) rather than bounce it until it is killed."""
    from backend.jobs.dispatch import resend

    lab.settings.dispatch_retry_s = 0.0
    assert resend(lab.app.state.session_factory, lab.settings, lab.dispatcher_real) in ([], [job_id])


def test_a_graceful_worker_stop_requeues_and_another_worker_resumes(lab, workers):
    """Issue 23, point 16, end to end: SIGTERM to a real worker (Celery's warm shutdown) stops the running
    stage within seconds, the job goes back to the queue as the next attempt, and the next worker resumes it
    from the last checkpoint: no trial lost or stored twice."""
    env = dict(LAB_TEST_STEPS="120", LAB_TEST_SLEEP="0.02", LAB_TEST_CKPT_EVERY="10")
    first = workers(**env)
    job_id = submit(lab)
    wait_for(lab, job_id, lambda j: (j["metrics"] or {}).get("step", 0) >= 25, what="a few checkpoints")
    t0 = time.monotonic()
    first.proc.send_signal(signal.SIGTERM)
    job = wait_for(lab, job_id, lambda j: j["status"] != "running", timeout=30, what="the requeue")
    first.proc.wait(30)
    assert time.monotonic() - t0 < 15, "the stage did not stop within the grace period"
    assert job["status"] == "queued" and job["attempt"] == 2, job
    _outbox_pass(lab, job_id)
    workers(**env)
    job = wait_for(lab, job_id, lambda j: j["status"] in ("succeeded", "failed", "lost"), timeout=240, what="success")
    assert job["status"] == "succeeded" and "resumed from step" in job["log_tail"], job
    uids = [t["uid"] for t in lab.get(f"/trials?job_id={job_id}&limit=500").json()["items"]]
    assert len(uids) == len(set(uids)) == 12


def test_a_graceful_stop_checkpoints_the_current_step_and_the_next_attempt_resumes_there(lab, workers, monkeypatch):
    """Issue 23, point 16, with the real training loop in a prefork worker (as `fardp-lab worker` runs it):
    SIGTERM mid-stage makes the stage save a checkpoint at its current step (past the last periodic one) and
    return; the worker exits inside the grace period; the next attempt resumes from exactly that step, not from
    the periodic checkpoint or from 0."""
    from lab_stages import LOOP_REF, LOOP_STAGE

    monkeypatch.setitem(pipeline.STAGES, LOOP_STAGE, LOOP_REF)
    env = dict(LAB_TEST_STEPS="1000", LAB_TEST_SLEEP="0.01", LAB_TEST_CKPT_EVERY="500", LAB_TEST_POOL="prefork")
    first = workers(**env)
    r = lab.post("/jobs", {"task": "dual_button_press", "stages": [LOOP_STAGE]})
    assert r.status_code == 201, r.text
    job_id = r.json()["id"]
    wait_for(lab, job_id, lambda j: (j["metrics"] or {}).get("step", 0) >= 520, what="the periodic checkpoint")
    t0 = time.monotonic()
    first.proc.send_signal(signal.SIGTERM)
    first.proc.wait(30)
    exit_s = time.monotonic() - t0
    job = lab.get(f"/jobs/{job_id}").json()
    assert job["status"] == "queued" and job["attempt"] == 2, job
    steps = sorted(row.meta["step"] for row in _checkpoints_are_whole(lab, job_id, stand_in=False))
    stopped_at = steps[-1]
    assert steps == [500, stopped_at] and 520 <= stopped_at < 1000, steps  # one periodic, one at the stop
    assert exit_s < 15, f"the worker took {exit_s:.1f} s to exit"  # `fardp-lab up`'s grace (FARDP_STOP_GRACE_S)
    assert job["metrics"]["step"] == stopped_at, job["metrics"]  # saved at the step it had reached
    _outbox_pass(lab, job_id)
    workers(**env)
    job = wait_for(lab, job_id, lambda j: j["status"] in ("succeeded", "failed", "lost"), timeout=120, what="success")
    assert job["status"] == "succeeded", job
    assert f"resumed from step {stopped_at}" in job["log_tail"], job["log_tail"]
    result = {k: v for k, v in job["stages"][0]["result"].items() if k != "provenance"}  # the lineage's
    assert result == {"started_at": stopped_at, "steps": 1000}, job["stages"]
    print(f"SIGTERM at step >= 520: checkpoint at step {stopped_at}, worker exited in {exit_s:.1f} s")


@pytest.mark.parametrize("concurrency", [1, 2])
def test_a_worker_stage_runs_its_share_of_the_cores_with_passive_openmp_threads(lab, workers, monkeypatch,
                                                                                  concurrency):
    """Issue 46: a prefork worker's pool processes share the usable cores (fardp.threads); a stage asking for 2
    threads gets at most its share, libgomp waits passively, and the job row says what the stage ran with."""
    from lab_stages import THREADS_REF, THREADS_STAGE

    from fardp import threads

    if concurrency == 2 and lab.settings.resolved_broker_url.startswith("redis"):
        pytest.skip("one broker suffices for the concurrency case")
    monkeypatch.setitem(pipeline.STAGES, THREADS_STAGE, THREADS_REF)
    for key in ("OMP_WAIT_POLICY", "OMP_NUM_THREADS", threads.THREADS_ENV, threads.CONCURRENCY_ENV):
        monkeypatch.delenv(key, raising=False)  # the worker starts from a plain environment
    workers(LAB_TEST_POOL="prefork", LAB_TEST_CONCURRENCY=str(concurrency), LAB_TEST_THREADS="2")
    r = lab.post("/jobs", {"task": "dual_button_press", "stages": [THREADS_STAGE]})
    assert r.status_code == 201, r.text
    job = wait_for(lab, r.json()["id"], lambda j: j["status"] in ("succeeded", "failed", "lost"), what="success")
    assert job["status"] == "succeeded", job
    expected = max(1, min(2, threads.usable_cores() // concurrency))
    result = job["stages"][0]["result"]
    assert result["num_threads"] == expected and result["omp_wait_policy"] == "PASSIVE", result
    assert result["provenance"]["threads"] == expected and result["provenance"]["omp_wait_policy"] == "PASSIVE"
    assert job["metrics"]["threads"] == expected  # shown on the job page while the stage runs
