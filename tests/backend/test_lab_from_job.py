"""Issue 22, jobs that build on earlier jobs: ``from_job`` reuses a finished job's run folder read-only (its
demos and Stage 1..3 checkpoints), only the named stages run, into the new job's own folder; a stage list that
cannot run without a source is refused at submit, naming what is missing."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from backend.jobs.models import Job, JobStage
from backend.db import utcnow
from fardp import pipeline
from lab_helpers import Lab


@pytest.fixture
def lab(db_url, tmp_path):
    return Lab(db_url, tmp_path, events_poll_s=0.05, progress_flush_s=0.0)


def _finished_job(lab: Lab, tmp_path: Path, status="succeeded", method="fardp", task="dual_button_press",
                  stages=pipeline.STAGE_ORDER) -> int:
    """A job row as a worker leaves it (no run needed to test the checks)."""
    with lab.app.state.session_factory() as s:
        job = Job(task=task, method=method, preset="tiny", overrides=[], seed=0, config={}, status=status,
                  attempt=1, metrics={}, metrics_history=[], workdir=str(tmp_path / "src"), created_at=utcnow(),
                  updated_at=utcnow(), stages=[JobStage(position=i, name=n, status="succeeded", result={})
                                               for i, n in enumerate(stages)])
        s.add(job)
        s.commit()
        return job.id


def test_an_eval_alone_without_a_source_is_refused_naming_the_missing_stages(lab):
    r = lab.post("/jobs", {"task": "dual_button_press", "stages": ["eval"]})
    assert r.status_code == 422, r.text
    body = r.json()
    assert body["field"] == "stages" and body["missing"] == ["demos", "stage1", "stage2", "stage3"]
    assert "from_job" in body["detail"] and "eval needs" in body["detail"]
    # a gap is refused too: the eval would read a Stage 3 nothing makes
    r = lab.post("/jobs", {"task": "dual_button_press", "stages": ["demos", "stage1", "stage2", "eval"]})
    assert r.status_code == 422 and r.json()["missing"] == ["stage3"], r.text
    assert lab.get("/jobs").json()["total"] == 0 and lab.dispatcher.sent == []


@pytest.mark.parametrize("case,needle", [
    ("missing", "there is no job"), ("running", "is running"), ("method", "ran method 'dp'"),
    ("task", "ran task"), ("short", "has no finished stage3")])
def test_a_source_job_that_cannot_be_reused_is_refused_naming_from_job(lab, tmp_path, case, needle):
    if case == "missing":
        src = 9999
    elif case == "running":
        src = _finished_job(lab, tmp_path, status="running")
    elif case == "method":
        src = _finished_job(lab, tmp_path, method="dp")
    elif case == "task":
        other = next(t for t in __import__("fardp.vocabulary.tasks", fromlist=["TASK_NAMES"]).TASK_NAMES
                     if t != "dual_button_press")
        src = _finished_job(lab, tmp_path, task=other)
    else:
        src = _finished_job(lab, tmp_path, stages=("demos", "stage1", "stage2"))
    r = lab.post("/jobs", {"task": "dual_button_press", "method": "fardp", "stages": ["eval"], "from_job": src})
    assert r.status_code == 422, r.text
    assert r.json()["field"] == "from_job" and needle in r.json()["detail"], r.json()
    assert lab.dispatcher.sent == []


def test_from_job_reuses_the_stages_before_the_first_named_one(lab, tmp_path):
    src = _finished_job(lab, tmp_path)
    r = lab.post("/jobs", {"task": "dual_button_press", "stages": ["stage3", "eval"], "from_job": src})
    assert r.status_code == 201, r.text
    job = r.json()
    assert job["from_job"] == src
    assert [(s["name"], s["status"]) for s in job["stages"]] == [
        ("demos", "reused"), ("stage1", "reused"), ("stage2", "reused"), ("stage3", "pending"), ("eval", "pending")]
    assert job["stages"][0]["result"]["reused_from"] == {"job_id": src, "stage": "demos"}


def _snapshot(folder: Path) -> dict:
    return {str(p.relative_to(folder)): (p.stat().st_mtime_ns, p.stat().st_size)
            for p in sorted(folder.rglob("*"))}


@pytest.mark.slow
def test_an_eval_only_job_from_job_records_its_tau_and_never_writes_the_source(lab, monkeypatch):
    """The real tiny stages (few steps): a training job, then an eval-only job built on it with runtime.tau=8."""
    from backend.worker.runner import run_job_attempt

    monkeypatch.setenv("MUJOCO_GL", "egl")
    few = ["stage1.steps=30", "stage3.optim.steps=20", "eval.trials=1"]
    r = lab.post("/jobs", {"task": "dual_button_press", "stages": ["demos", "stage1", "stage2", "stage3"],
                           "overrides": few})
    assert r.status_code == 201, r.text
    src = r.json()["id"]
    assert run_job_attempt(lab.settings, src, 1) == "succeeded", lab.get(f"/jobs/{src}").json()["message"]
    src_dir = lab.settings.resolved_artifact_root / "jobs" / str(src) / "work"
    before = _snapshot(src_dir)

    r = lab.post("/jobs", {"task": "dual_button_press", "stages": ["eval"], "from_job": src,
                           "overrides": few + ["runtime.tau=8"]})
    assert r.status_code == 201, r.text
    new = r.json()["id"]
    assert run_job_attempt(lab.settings, new, 1) == "succeeded", lab.get(f"/jobs/{new}").json()["error"]
    assert _snapshot(src_dir) == before, "the source run folder was written to"

    job = lab.get(f"/jobs/{new}").json()
    assert [(s["name"], s["status"]) for s in job["stages"]] == [
        ("demos", "reused"), ("stage1", "reused"), ("stage2", "reused"), ("stage3", "reused"), ("eval", "succeeded")]
    new_dir = lab.settings.resolved_artifact_root / "jobs" / str(new) / "work"
    linked = new_dir / "stage3" / "stage3.pt"
    # the store is a local folder: the reused file links read-only to the store's object of the same bytes
    store_root = lab.settings.resolved_artifact_root
    assert linked.is_symlink() and store_root in linked.resolve().parents
    assert linked.read_bytes() == (src_dir / "stage3" / "stage3.pt").read_bytes()
    assert (new_dir / "eval" / "DONE.json").exists() and not (src_dir / "eval").exists()

    trials = lab.get(f"/trials?job_id={new}&limit=50").json()
    assert trials["total"] == 1
    detail = lab.get(f"/trials/{trials['items'][0]['id']}").json()
    assert detail["info"]["tau"] == 8.0 and detail["config"]["runtime"]["tau"] == 8.0

    # the lineage shows the source job's stages and checkpoints it reused
    lineage = lab.get(f"/jobs/{new}/lineage").json()
    src_lineage = {s["name"]: s for s in lab.get(f"/jobs/{src}/lineage").json()["stages"]}
    for st in lineage["stages"][:4]:
        assert st["reused_from_job"] == src
        assert [c["sha256"] for c in st["checkpoints"]] == [c["sha256"] for c in src_lineage[st["name"]]["checkpoints"]]
    assert lineage["stages"][3]["checkpoints"], "Stage 3's checkpoint is in the new job's lineage"
    assert os.path.exists(new_dir / "config.yaml")
