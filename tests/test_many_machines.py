"""Workers on many machines (issue 40): three worker processes, each with its own scratch folder and host name and
no disk in common, against one database and broker, with the artifact store on an S3 server (moto's
``ThreadedMotoServer``, in-process: it speaks the S3 wire protocol, as MinIO does in production) and, the same
suite, on a local folder (the embedded default's kind of store). A worker's scratch is deleted when it is killed,
so whatever the next worker resumes from can only have come from the store."""
from __future__ import annotations

import io
import os
import shutil
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE / "backend"))

from lab_helpers import Lab  # noqa: E402
from lab_stages import LOOP_REF, LOOP_STAGE, REF, STAGE  # noqa: E402

FAST = dict(heartbeat_interval_s=0.3, heartbeat_timeout_s=2.0, progress_flush_s=0.1, keep_checkpoints=0,
            artifact_timeout_s=2.0)
AWS = {"AWS_ACCESS_KEY_ID": "test", "AWS_SECRET_ACCESS_KEY": "test", "AWS_DEFAULT_REGION": "us-east-1"}


@pytest.fixture(scope="module")
def s3_endpoint():
    moto_server = pytest.importorskip("moto.server", reason="moto[server] is not installed (pip install "
                                      "'moto[server]'): the S3 variant needs an in-process S3 server")
    pytest.importorskip("s3fs", reason="s3fs is not installed (the lab extra): no S3 store")
    server = moto_server.ThreadedMotoServer(ip_address="127.0.0.1", port=0, verbose=False)
    server.start()
    host, port = server.get_host_and_port()
    yield f"http://{host}:{port}"
    server.stop()


@pytest.fixture(params=["s3", "folder"])
def store_env(request, tmp_path, monkeypatch):
    """The settings that name the store, for the API (this process) and every worker."""
    if request.param == "folder":
        folder = tmp_path / "store"  # the one thing the machines share: a shared file system's mount
        folder.mkdir()
        return {"FARDP_ARTIFACT_URL": folder.as_uri()}
    endpoint = request.getfixturevalue("s3_endpoint")
    import boto3

    for k, v in AWS.items():
        monkeypatch.setenv(k, v)
    bucket = f"lab-{uuid.uuid4().hex[:8]}"
    boto3.client("s3", endpoint_url=endpoint).create_bucket(Bucket=bucket)
    return {"FARDP_ARTIFACT_URL": f"s3://{bucket}/artifacts", "FARDP_ARTIFACT_ENDPOINT_URL": endpoint, **AWS}


@pytest.fixture
def lab(tmp_path, store_env, monkeypatch):
    from backend.jobs.dispatch import Dispatcher
    from backend.migrate import upgrade
    from fardp import pipeline

    for name, ref in ((STAGE, REF), (LOOP_STAGE, LOOP_REF)):  # what the API accepts (lab_worker.py runs them)
        monkeypatch.setitem(pipeline.STAGES, name, ref)

    db = f"sqlite:///{tmp_path / 'lab.sqlite'}"
    upgrade(db)
    lab = Lab(db, tmp_path / "api", broker_url=f"sqla+sqlite:///{tmp_path / 'broker.sqlite'}",
              queue=f"lab-{uuid.uuid4().hex[:6]}", artifact_url=store_env["FARDP_ARTIFACT_URL"],
              artifact_endpoint_url=store_env.get("FARDP_ARTIFACT_ENDPOINT_URL"), **FAST)
    lab.store_env = store_env
    lab.tmp = tmp_path
    lab.dispatcher_real = Dispatcher(lab.settings)
    lab.app.state.dispatcher = lab.dispatcher_real
    return lab


class Machine:
    """One worker process standing for a machine: its own host name, data folder and scratch folder."""

    def __init__(self, lab: Lab, host: str, queues: str, **env):
        s = lab.settings
        self.host = host
        self.home = lab.tmp / host
        self.scratch = self.home / "scratch"
        self.env = {**{k: v for k, v in os.environ.items() if not k.startswith("FARDP_")},
                    "PYTHONPATH": f"{ROOT}{os.pathsep}{HERE / 'backend'}", "OMP_NUM_THREADS": "1",
                    "FARDP_DATA_DIR": str(self.home / "data"), "FARDP_SCRATCH_DIR": str(self.scratch),
                    "FARDP_WORKER_HOST": host, "FARDP_WORKER_QUEUES": queues,
                    "FARDP_DATABASE_URL": s.resolved_database_url, "FARDP_BROKER_URL": s.resolved_broker_url,
                    "FARDP_QUEUE": s.queue, "FARDP_HEARTBEAT_INTERVAL_S": str(s.heartbeat_interval_s),
                    "FARDP_HEARTBEAT_TIMEOUT_S": str(s.heartbeat_timeout_s),
                    "FARDP_PROGRESS_FLUSH_S": str(s.progress_flush_s), "FARDP_KEEP_CHECKPOINTS": "0",
                    "FARDP_ARTIFACT_TIMEOUT_S": "2", "LAB_TEST_SLEEP": "0.03", "LAB_TEST_CKPT_EVERY": "10",
                    "LAB_TEST_UID_PER_JOB": "1",  # two jobs of one test store their stand-in trials apart
                    **lab.store_env, **env}
        self.log_path = lab.tmp / f"{host}.log"
        self.log = open(self.log_path, "ab")
        self.proc = subprocess.Popen([sys.executable, str(HERE / "backend" / "lab_worker.py")], env=self.env,
                                     cwd=ROOT, stdout=self.log, stderr=subprocess.STDOUT, start_new_session=True)

    def kill(self, wipe: bool = True):
        """SIGKILL, and (``wipe``) its disk goes with it: nothing on it can help the next worker."""
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait(10)
        if wipe:
            shutil.rmtree(self.home, ignore_errors=True)

    def close(self):
        self.kill(wipe=False)
        self.log.close()


@pytest.fixture
def machines(lab):
    started: list[Machine] = []

    def start(host: str, queues: str = "gpu", **env) -> Machine:
        m = Machine(lab, host, queues, **env)
        started.append(m)
        return m

    yield start
    for m in started:
        m.close()


def _logs(lab) -> str:
    return "\n".join(f"--- {p.name}\n{p.read_text(errors='replace')[-2500:]}" for p in sorted(lab.tmp.glob("*.log")))


def wait_for(lab, job_id, pred, timeout=90.0, what=""):
    deadline = time.monotonic() + timeout
    job = None
    while time.monotonic() < deadline:
        job = lab.get(f"/jobs/{job_id}").json()
        if pred(job):
            return job
        time.sleep(0.2)
    raise AssertionError(f"timed out waiting for {what}: {job}\n{_logs(lab)}")


def submit(lab, **body) -> int:
    r = lab.post("/jobs", {"task": "dual_button_press", "queue": "gpu", **body})
    assert r.status_code == 201, r.text
    return r.json()["id"]


def _final_state(lab, job_id):
    """The job's final loop.pt, downloaded through the API from the store."""
    import torch

    rows = lab.get(f"/jobs/{job_id}/checkpoints").json()
    last = max(rows, key=lambda r: r["meta"]["step"])
    r = lab.client.get(f"/api/v1/checkpoints/{last['id']}/file", headers=lab.h())
    assert r.status_code == 200, r.text
    return last["meta"]["step"], torch.load(io.BytesIO(r.content), weights_only=False)["state"]


def _assert_same_tensors(a, b, where="state"):
    import torch

    if isinstance(a, torch.Tensor):
        assert torch.equal(a, b), where
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for k in a:
            _assert_same_tensors(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_same_tensors(x, y, f"{where}[{i}]")
    else:
        assert a == b, where


def _reap_when_silent(lab, job_id, max_attempts=None):
    from backend.worker.reaper import reap

    time.sleep(lab.settings.heartbeat_timeout_s + 0.5)
    settings = lab.settings if max_attempts is None else lab.settings.model_copy(update={"max_attempts": max_attempts})
    reap(lab.app.state.session_factory, settings, lab.dispatcher_real)
    return lab.get(f"/jobs/{job_id}").json()


def test_a_job_killed_with_its_machine_resumes_on_another_from_the_stored_checkpoint(lab, machines):
    """SIGKILL mid-training, the machine's disk gone; another machine resumes from the last stored checkpoint and
    ends where an uninterrupted run ends, tensor for tensor (weights, EMA, optimiser, RNG); the trials after it
    are the same ones."""
    steps = dict(LAB_TEST_STEPS="60")
    a = machines("host-a", **steps)
    job_id = submit(lab, stages=[LOOP_STAGE, STAGE])
    wait_for(lab, job_id, lambda j: j["metrics"].get("step", 0) >= 25 and j["current_stage"] == LOOP_STAGE,
             what="a few stored checkpoints")
    a.kill()
    job = _reap_when_silent(lab, job_id)
    assert job["status"] == "queued" and job["attempt"] == 2, job
    b = machines("host-b", **steps)
    job = wait_for(lab, job_id, lambda j: j["status"] not in ("queued", "running"), what="the resumed job")
    assert job["status"] == "succeeded", (job, _logs(lab))
    detail = lab.get(f"/jobs/{job_id}").json()
    assert "fetched" in detail["log_tail"] and "resumed from step" in detail["log_tail"], detail["log_tail"]
    resumed_at = detail["stages"][0]["result"]["started_at"]
    assert 20 <= resumed_at < 60, resumed_at
    assert [s["host"].split(":")[0] for s in detail["stages"]] == ["host-b", "host-b"]
    assert [s["queue"] for s in detail["stages"]] == ["gpu", "gpu"] and detail["queue"] == "gpu"

    fresh = submit(lab, stages=[LOOP_STAGE, STAGE])  # the same job, never interrupted
    job2 = wait_for(lab, fresh, lambda j: j["status"] not in ("queued", "running"), what="the uninterrupted job")
    assert job2["status"] == "succeeded", (job2["message"], _logs(lab))
    assert job2["stages"][0]["result"]["started_at"] == 0
    (n1, s1), (n2, s2) = _final_state(lab, job_id), _final_state(lab, fresh)
    assert n1 == n2 == 60 and s1["step"] == s2["step"] == 60
    _assert_same_tensors(s1, s2)
    trials = [sorted((t["seed"], t["outcome"]) for t in lab.get(f"/trials?job_id={j}&limit=100").json()["items"])
              for j in (job_id, fresh)]
    assert trials[0] == trials[1] and len(trials[0]) == 6
    assert b.proc.poll() is None


def test_from_job_across_machines_without_a_shared_disk(lab, machines):
    from sqlalchemy import select

    from backend.artifacts.models import RunFile
    from backend.artifacts.store import ArtifactStore

    a = machines("host-a", LAB_TEST_STEPS="20", LAB_TEST_STANDIN_DEMOS="1")
    src = submit(lab, stages=["demos", STAGE])
    assert wait_for(lab, src, lambda j: j["status"] not in ("queued", "running"))["status"] == "succeeded"
    deadline = time.monotonic() + 15  # removed just after the job's end is recorded
    while (a.scratch / "jobs" / str(src)).exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not (a.scratch / "jobs" / str(src)).exists(), "a finished job's scratch is removed"
    rel = "demos/demos.zarr/episode_0/actions.bin"
    with lab.app.state.session_factory() as s:
        row = s.scalar(select(RunFile).where(RunFile.job_id == src, RunFile.path == rel))
    want = ArtifactStore.from_settings(lab.settings).fetch(row.key, row.sha256, lab.tmp / "src.bin").read_bytes()
    a.kill()  # its disk too
    b = machines("host-b", LAB_TEST_STEPS="20", FARDP_KEEP_SCRATCH="1")  # kept, to look at what it fetched
    new = submit(lab, stages=[LOOP_STAGE], from_job=src)
    job = wait_for(lab, new, lambda j: j["status"] not in ("queued", "running"))
    assert job["status"] == "succeeded", (job, _logs(lab))
    assert [(s["name"], s["status"]) for s in job["stages"]] == [("demos", "reused"), (LOOP_STAGE, "succeeded")]
    got = b.scratch / "jobs" / str(new) / "work" / "demos" / "demos.zarr" / "episode_0" / "actions.bin"
    assert got.read_bytes() == want
    if lab.store_env["FARDP_ARTIFACT_URL"].startswith("file:"):  # a folder store: linked to the store's object
        assert got.is_symlink() and Path(lab.store_env["FARDP_ARTIFACT_URL"][7:]) in got.resolve().parents
    else:
        assert not got.is_symlink()
    assert "reused from job" in lab.get(f"/jobs/{new}").json()["log_tail"]


def test_a_gpu_job_waits_for_a_gpu_worker_and_its_cpu_stage_goes_to_a_cpu_worker(lab, machines):
    machines("cpu-box", queues="cpu", LAB_TEST_STEPS="10")
    job_id = submit(lab, stages=[LOOP_STAGE, STAGE], stage_queues={STAGE: "cpu"})
    time.sleep(3)  # the cpu worker is up and beating, and has had every chance to take it
    job = lab.get(f"/jobs/{job_id}").json()
    assert job["status"] == "queued" and job["queue"] == "gpu" and job["queue_served"] is False, job
    machines("gpu-box", queues="gpu", LAB_TEST_STEPS="10")
    job = wait_for(lab, job_id, lambda j: j["status"] not in ("queued", "running"), what="the routed job")
    assert job["status"] == "succeeded", (job, _logs(lab))
    assert [(s["name"], s["queue"], s["host"].split(":")[0]) for s in job["stages"]] == [
        (LOOP_STAGE, "gpu", "gpu-box"), (STAGE, "cpu", "cpu-box")]


def test_a_corrupted_object_is_refused_naming_it(lab, machines):
    from backend.artifacts.store import ArtifactStore, CorruptObject

    machines("host-a", LAB_TEST_STEPS="10")
    job_id = submit(lab, stages=[LOOP_STAGE])
    assert wait_for(lab, job_id, lambda j: j["status"] not in ("queued", "running"))["status"] == "succeeded"
    row = max(lab.get(f"/jobs/{job_id}/checkpoints").json(), key=lambda r: r["id"])
    store = ArtifactStore.from_settings(lab.settings)
    bad = lab.tmp / "bad.pt"
    bad.write_bytes(b"not the checkpoint")
    if store.local_root is not None:
        (store.local_root / row["path"]).write_bytes(bad.read_bytes())
    else:
        store.fs.put_file(str(bad), f"{store.base}/{row['path']}")
    r = lab.client.get(f"/api/v1/checkpoints/{row['id']}/file", headers=lab.h())
    assert r.status_code == 409 and row["path"] in r.json()["detail"] and "corrupt" in r.json()["detail"], r.text
    with pytest.raises(CorruptObject, match=row["path"]):
        store.fetch(row["path"], row["sha256"], lab.tmp / "out.pt")
    assert not (lab.tmp / "out.pt").exists()


def test_a_worker_that_cannot_reach_the_store_fails_the_attempt_and_the_job_is_retried(lab, machines):
    from sqlalchemy import select

    from backend.artifacts.models import RunFile

    if lab.store_env["FARDP_ARTIFACT_URL"].startswith("file:"):
        unreachable = {"FARDP_ARTIFACT_URL": (lab.tmp / "not-mounted" / "store").as_uri()}
        (lab.tmp / "not-mounted").write_text("a file where the share's mount point should be")
    else:
        unreachable = {"FARDP_ARTIFACT_ENDPOINT_URL": "http://127.0.0.1:9"}  # nothing listens there
    attempts = 20  # the cut-off machine may fail several attempts before it is killed: none may run out
    cut_off = machines("cut-off", LAB_TEST_STEPS="10", FARDP_MAX_ATTEMPTS=str(attempts), **unreachable)
    job_id = submit(lab, stages=[LOOP_STAGE])
    job = wait_for(lab, job_id, lambda j: j["attempt"] >= 2, what="the failed attempt")
    cut_off.kill()
    log_tail = lab.get(f"/jobs/{job_id}").json()["log_tail"]
    assert "attempt 1 failed on cut-off" in log_tail and "StoreUnavailable: artifact store" in log_tail, log_tail
    with lab.app.state.session_factory() as s:
        assert list(s.scalars(select(RunFile).where(RunFile.job_id == job_id))) == [], "nothing half-written"
    if lab.get(f"/jobs/{job_id}").json()["status"] == "running":  # killed while it held the next attempt
        _reap_when_silent(lab, job_id, max_attempts=attempts)  # the lab allows what the cut-off machine did
    # killed between requeueing and sending, the attempt waits for the API's outbox pass: send it now (a repeated
    # message is harmless)
    from backend.jobs.dispatch import send_and_record

    job = lab.get(f"/jobs/{job_id}").json()
    with lab.app.state.session_factory() as s:
        send_and_record(s.get_bind(), lab.dispatcher_real, job_id, job["attempt"])
    machines("host-b", LAB_TEST_STEPS="10")
    job = wait_for(lab, job_id, lambda j: j["status"] not in ("queued", "running"), what="the retried job")
    assert job["status"] == "succeeded" and job["stages"][0]["host"].startswith("host-b"), (job, _logs(lab))


TINY_FAST = ["stage1.optim.steps=150", "stage1.optim.ckpt_every=25", "stage2.optim.steps=20",
             "stage3.optim.steps=20", "eval.trials=2"]


@pytest.mark.slow
def test_the_real_tiny_pipeline_killed_mid_stage1_ends_as_an_uninterrupted_one(lab, machines):
    """The real stages (tiny preset, shortened): the machine running Stage 1 is SIGKILLed after a stored
    checkpoint, its disk gone; another resumes Stage 1 from that checkpoint and the job ends with the same Stage 1
    step count, the same Stage 1 weights and the same eval trials (seed for seed) as an uninterrupted job."""
    import torch

    from fardp import pipeline

    env = dict(MUJOCO_GL="egl", LAB_TEST_SLEEP="0")
    a = machines("host-a", **env)
    body = dict(method="fardp", preset="tiny", stages=list(pipeline.STAGE_ORDER), overrides=TINY_FAST)
    job_id = submit(lab, **body)

    def stage1_ckpt(j):
        rows = lab.get(f"/jobs/{job_id}/checkpoints").json()
        return j["current_stage"] == "stage1" and any(r["stage"] == "stage1" for r in rows)

    wait_for(lab, job_id, stage1_ckpt, timeout=240, what="a stored Stage 1 checkpoint")
    a.kill()
    killed_at = max(r["meta"]["step"] for r in lab.get(f"/jobs/{job_id}/checkpoints").json() if r["stage"] == "stage1")
    assert killed_at < 150, "Stage 1 finished before the kill: nothing to resume"
    assert _reap_when_silent(lab, job_id)["status"] == "queued"
    machines("host-b", **env)
    job = wait_for(lab, job_id, lambda j: j["status"] not in ("queued", "running"), timeout=600, what="resumed job")
    assert job["status"] == "succeeded", (job["message"], _logs(lab))
    detail = lab.get(f"/jobs/{job_id}").json()
    steps = [m["step"] for m in detail["metrics_history"] if m.get("stage") == "stage1" and "step" in m]
    # resumed from the stored checkpoint, not from step 0: no step at or below it is logged twice
    assert steps[-1] == 150 and all(steps.count(s) == 1 for s in steps if s <= killed_at), (killed_at, steps)
    assert {s["name"]: s["host"].split(":")[0] for s in detail["stages"]}["eval"] == "host-b"

    fresh = submit(lab, **body)
    job2 = wait_for(lab, fresh, lambda j: j["status"] not in ("queued", "running"), timeout=600, what="fresh job")
    assert job2["status"] == "succeeded", (job2["message"], _logs(lab))
    for j in (detail, lab.get(f"/jobs/{fresh}").json()):
        assert next(s for s in j["stages"] if s["name"] == "stage1")["result"]["final"]["step"] == 150

    def stage1_weights(jid):
        rows = [r for r in lab.get(f"/jobs/{jid}/checkpoints").json() if r["stage"] == "stage1"]
        last = max(rows, key=lambda r: r["meta"]["step"])
        r = lab.client.get(f"/api/v1/checkpoints/{last['id']}/file", headers=lab.h())
        return torch.load(io.BytesIO(r.content), weights_only=False)

    w1, w2 = stage1_weights(job_id), stage1_weights(fresh)
    _assert_same_tensors(w1["state"]["model"], w2["state"]["model"], "stage1.model")
    _assert_same_tensors(w1["state"]["ema"], w2["state"]["ema"], "stage1.ema")
    trials = [sorted((t["seed"], t["outcome"]) for t in lab.get(f"/trials?job_id={jid}&limit=100").json()["items"])
              for jid in (job_id, fresh)]
    assert trials[0] == trials[1] and trials[0], trials
