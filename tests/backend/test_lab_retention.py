"""Issue 22, checkpoint retention: the store keeps the newest ``keep_checkpoints`` of each stage (default 2:
the final and the last before it), removes the older periodic copies, and a stage still resumes afterwards."""
from __future__ import annotations

import pytest
from sqlalchemy import delete, select, update

from backend.artifacts.models import Checkpoint
from backend.jobs.models import Job, JobStage
from backend.artifacts.models import RunFile
from fardp import pipeline
from lab_helpers import Lab
from lab_stages import LOOP_REF, LOOP_STAGE


@pytest.fixture
def loop_stage(monkeypatch):
    monkeypatch.setitem(pipeline.STAGES, LOOP_STAGE, LOOP_REF)
    monkeypatch.setenv("LAB_TEST_SLEEP", "0")
    monkeypatch.setenv("LAB_TEST_CKPT_EVERY", "5")
    return LOOP_STAGE


def _rows(lab, job_id):
    with lab.app.state.session_factory() as s:
        return list(s.scalars(select(Checkpoint).where(Checkpoint.job_id == job_id).order_by(Checkpoint.id)))


def _store_files(lab):
    return sorted(p for p in (lab.settings.resolved_artifact_root / "checkpoints").rglob("*") if p.is_file())


def test_old_periodic_checkpoints_are_removed_and_the_stage_still_resumes(db_url, tmp_path, loop_stage, monkeypatch):
    from backend.worker.runner import run_job_attempt

    lab = Lab(db_url, tmp_path, progress_flush_s=0.0)
    assert lab.settings.keep_checkpoints == 2
    monkeypatch.setenv("LAB_TEST_STEPS", "30")  # six periodic saves: steps 5..30
    job_id = lab.post("/jobs", {"task": "dual_button_press", "stages": [loop_stage]}).json()["id"]
    assert run_job_attempt(lab.settings, job_id, 1) == "succeeded"
    rows = _rows(lab, job_id)
    assert [r.meta["step"] for r in rows] == [25, 30]  # the last and the final
    assert {p.relative_to(lab.settings.resolved_artifact_root).as_posix() for p in _store_files(lab)} == \
        {r.path for r in rows}, "the older copies are deleted from the store"
    assert all((lab.settings.resolved_artifact_root / r.path).exists() for r in rows)
    assert "older one(s) removed" in lab.get(f"/jobs/{job_id}").json()["log_tail"]

    # resume: the stage is interrupted (its DONE.json gone, the job failed) and retried with more steps; it starts
    # from its run folder's checkpoint at step 30, and retention goes on
    (lab.settings.resolved_artifact_root / "jobs" / str(job_id) / "work" / loop_stage / "DONE.json").unlink()
    with lab.app.state.session_factory() as s:  # ... in the store's copy of the run folder too
        s.execute(delete(RunFile).where(RunFile.job_id == job_id, RunFile.path == f"{loop_stage}/DONE.json"))
        s.execute(update(Job).where(Job.id == job_id).values(status="failed"))
        s.execute(update(JobStage).where(JobStage.job_id == job_id).values(status="failed"))
        s.commit()
    assert lab.post(f"/jobs/{job_id}/retry", {}).status_code == 200
    monkeypatch.setenv("LAB_TEST_STEPS", "50")
    assert run_job_attempt(lab.settings, job_id, 2) == "succeeded"
    job = lab.get(f"/jobs/{job_id}").json()
    assert job["stages"][0]["result"]["started_at"] == 30 and job["stages"][0]["result"]["steps"] == 50
    assert [r.meta["step"] for r in _rows(lab, job_id)] == [45, 50]
    assert len(_store_files(lab)) == 2


def test_keep_checkpoints_0_keeps_every_one(db_url, tmp_path, loop_stage, monkeypatch):
    from backend.worker.runner import run_job_attempt

    lab = Lab(db_url, tmp_path, progress_flush_s=0.0, keep_checkpoints=0)
    monkeypatch.setenv("LAB_TEST_STEPS", "20")
    job_id = lab.post("/jobs", {"task": "dual_button_press", "stages": [loop_stage]}).json()["id"]
    assert run_job_attempt(lab.settings, job_id, 1) == "succeeded"
    assert [r.meta["step"] for r in _rows(lab, job_id)] == [5, 10, 15, 20]
    assert len(_store_files(lab)) == 4
