"""A worker and the artifact store (issue 40): a job's ``stage_queues`` is checked at submit; no upload runs inside
a database write transaction (SQLite has one writer at a time); a worker with a scratch folder of its own removes
it once the job has ended, and a job it failed resumes on another worker from the store."""
from __future__ import annotations

import tarfile
import io
from pathlib import Path

import pytest
from sqlalchemy import text, update

from backend.artifacts.store import ArtifactStore
from backend.db import make_engine
from backend.jobs.models import Job
from fardp import pipeline
from lab_helpers import Lab
from lab_stages import DEMOS_REF, LOOP_REF, LOOP_STAGE, REF, STAGE


@pytest.fixture
def stages(monkeypatch):
    for name, ref in ((STAGE, REF), (LOOP_STAGE, LOOP_REF), ("demos", DEMOS_REF)):
        monkeypatch.setitem(pipeline.STAGES, name, ref)
    monkeypatch.setenv("LAB_TEST_SLEEP", "0")
    monkeypatch.setenv("LAB_TEST_CKPT_EVERY", "5")
    monkeypatch.setenv("LAB_TEST_STEPS", "10")
    monkeypatch.setenv("LAB_TEST_UID_PER_JOB", "1")  # the stand-in trials of two jobs apart


# ---- stage_queues at submit ---------------------------------------------------------------------------------------
def test_stage_queues_naming_a_stage_the_job_does_not_run_is_a_422_naming_it(sqlite_url, tmp_path):
    lab = Lab(sqlite_url, tmp_path)
    r = lab.post("/jobs", {"task": "dual_button_press", "stages": ["demos", "stage1"],
                           "stage_queues": {"eval": "cpu"}})
    assert r.status_code == 422, r.text
    assert "stage_queues" in r.text and "'eval'" in r.text and "demos, stage1" in r.text, r.text
    r = lab.post("/jobs", {"task": "dual_button_press", "stages": ["demos", "stage1"],
                           "stage_queues": {"stage1": "gpu box"}})  # a queue name with a space
    assert r.status_code == 422 and "stage_queues" in r.text, r.text
    r = lab.post("/jobs", {"task": "dual_button_press", "stages": ["demos", "stage1"], "queue": "cpu",
                           "stage_queues": {"stage1": "gpu"}})
    assert r.status_code == 201, r.text
    assert [(s["name"], s["queue"]) for s in r.json()["stages"]] == [("demos", "cpu"), ("stage1", "gpu")]


# ---- no upload inside a write transaction -------------------------------------------------------------------------
def test_no_upload_runs_while_the_worker_holds_a_database_write_lock(sqlite_url, tmp_path, stages, monkeypatch):
    """Whenever the store is writing, another writer (another worker, the API) commits at once. The harness is a
    store whose writes first commit a write of another connection with a short busy timeout: were the worker's
    session holding SQLite's write lock (a trial row inserted, a checkpoint registered), that commit would fail
    with "database is locked"."""
    from backend.worker.runner import run_job_attempt

    lab = Lab(sqlite_url, tmp_path, progress_flush_s=0.0)
    job_id = lab.post("/jobs", {"task": "dual_button_press", "stages": [STAGE]}).json()["id"]
    other = lab.post("/jobs", {"task": "dual_button_press", "stages": [STAGE]}).json()["id"]
    engine = make_engine(sqlite_url, busy_timeout_ms=300)
    seen: list[str] = []

    def another_writer_commits(what: str) -> None:
        try:
            with engine.connect() as c:
                c.execute(update(Job).where(Job.id == other).values(message=f"written during {what}"))
                c.commit()
            seen.append("ok")
        except Exception as e:  # noqa: BLE001 - recorded, asserted below
            seen.append(f"{what}: {type(e).__name__}: {e}")

    for name in ("put_file", "put_files"):
        real = getattr(ArtifactStore, name)

        def writing(self, *a, _real=real, _name=name, **kw):
            another_writer_commits(_name)
            return _real(self, *a, **kw)

        monkeypatch.setattr(ArtifactStore, name, writing)
    assert run_job_attempt(lab.settings, job_id, 1) == "succeeded"
    engine.dispose()
    assert len(seen) >= 6, seen  # two trials, two checkpoints, the config and the stage's end, at least
    assert all(x == "ok" for x in seen), [x for x in seen if x != "ok"]
    with lab.app.state.session_factory() as s:
        assert s.execute(text("select count(*) from run_files where job_id = :j"), {"j": job_id}).scalar() > 0


# ---- scratch cleanup ----------------------------------------------------------------------------------------------
def _worker(lab: Lab, store: Path, host: str, **more):
    return lab.settings.model_copy(update={"artifact_url": store.as_uri(), "scratch_dir": lab.tmp / host / "scratch",
                                           "worker_host": host, **more})


def _tar_names(lab, job_id) -> set[str]:
    r = lab.client.get(f"/api/v1/jobs/{job_id}/run.tar.gz", headers=lab.h())
    assert r.status_code == 200, r.text
    with tarfile.open(fileobj=io.BytesIO(r.content), mode="r:gz") as tar:
        return {m.name for m in tar.getmembers() if m.isfile()}


@pytest.fixture
def lab(sqlite_url, tmp_path):
    store = tmp_path / "store"  # a shared file system's mount: the one thing the workers share
    lab = Lab(sqlite_url, tmp_path / "api", progress_flush_s=0.0, keep_checkpoints=0, artifact_url=store.as_uri())
    lab.tmp, lab.store = tmp_path, store
    return lab


def test_a_finished_job_leaves_no_scratch_and_its_run_is_read_from_the_store(lab, stages):
    from backend.worker.runner import run_job_attempt

    a = _worker(lab, lab.store, "host-a")
    job_id = lab.post("/jobs", {"task": "dual_button_press", "stages": ["demos", LOOP_STAGE]}).json()["id"]
    assert run_job_attempt(a, job_id, 1) == "succeeded"
    assert a.job_workdir(job_id).parent.parent.is_dir() and not a.job_workdir(job_id).parent.exists(), \
        "the scratch of a finished job is removed"
    names = _tar_names(lab, job_id)
    assert {f"job-{job_id}/{LOOP_STAGE}/loop.pt", f"job-{job_id}/demos/demos.zarr/episode_0/actions.bin"} <= names
    # from_job on another worker: the source's stage comes from the store, not from host-a's (gone) scratch
    b = _worker(lab, lab.store, "host-b", keep_scratch=True)
    new = lab.post("/jobs", {"task": "dual_button_press", "stages": [STAGE], "from_job": job_id}).json()["id"]
    assert run_job_attempt(b, new, 1) == "succeeded"
    got = b.job_workdir(new) / "demos" / "demos.zarr" / "episode_0" / "actions.bin"
    assert got.is_file() and lab.store in got.resolve().parents, "FARDP_KEEP_SCRATCH keeps it; linked to the store"


def test_a_job_failed_on_one_worker_resumes_on_another_after_its_scratch_is_gone(lab, stages, monkeypatch):
    from backend.worker.runner import run_job_attempt

    a, b = _worker(lab, lab.store, "host-a"), _worker(lab, lab.store, "host-b")
    monkeypatch.setenv("LAB_TEST_STEPS", "20")
    monkeypatch.setenv("LAB_TEST_FAIL_AT", "12")  # after the checkpoint at step 10
    job_id = lab.post("/jobs", {"task": "dual_button_press", "stages": [STAGE]}).json()["id"]
    assert run_job_attempt(a, job_id, 1) == "failed"
    assert not a.job_workdir(job_id).parent.exists(), "a job failed for good leaves no scratch either"
    monkeypatch.delenv("LAB_TEST_FAIL_AT")
    assert lab.post(f"/jobs/{job_id}/retry", {}).status_code == 200
    assert run_job_attempt(b, job_id, 2) == "succeeded"
    assert "resumed from step 10" in lab.get(f"/jobs/{job_id}").json()["log_tail"]
    assert not b.job_workdir(job_id).parent.exists()


def test_the_embedded_default_keeps_its_run_folder(sqlite_url, tmp_path, stages):
    """No FARDP_SCRATCH_DIR: the job runs in the run folder under the artifact root, which stays."""
    from backend.worker.runner import run_job_attempt

    lab = Lab(sqlite_url, tmp_path, progress_flush_s=0.0)
    job_id = lab.post("/jobs", {"task": "dual_button_press", "stages": [STAGE]}).json()["id"]
    assert run_job_attempt(lab.settings, job_id, 1) == "succeeded"
    assert (lab.settings.job_workdir(job_id) / STAGE / "DONE.json").is_file()


# ---- the lab-wide stage map --------------------------------------------------------------------------------------
@pytest.mark.parametrize("value", ["stage_1=gpu", "stage1", "stage1=gpu box", "eval=cpu,demo=cpu"])
def test_a_lab_wide_stage_map_that_routes_nothing_as_meant_stops_the_command_naming_the_setting(value, monkeypatch,
                                                                                                  tmp_path, capsys):
    """FARDP_STAGE_QUEUES with a misspelt stage or a bad queue would send that stage to the job's queue (a CPU
    worker's) without a word: the command stops at start, naming the setting and the part that is wrong."""
    from backend.cli import main
    from backend.settings import Settings, get_settings

    monkeypatch.setenv("FARDP_STAGE_QUEUES", value)
    monkeypatch.setenv("FARDP_DATA_DIR", str(tmp_path / "lab"))
    with pytest.raises(SystemExit) as e:
        main(["migrate", "--data-dir", str(tmp_path / "lab")])
    get_settings.cache_clear()
    assert "FARDP_STAGE_QUEUES" in str(e.value) and "Traceback" not in str(e.value), e.value
    assert not (tmp_path / "lab").exists() or not any((tmp_path / "lab").iterdir())  # nothing made
    assert Settings(stage_queues="demos=cpu, eval=cpu,stage1=gpu").stage_queue_map == {
        "demos": "cpu", "eval": "cpu", "stage1": "gpu"}
