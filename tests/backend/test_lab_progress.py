"""A stage that ends before reporting all of its work (an eval that resumed half its trials from an earlier
attempt reports 50% last) is shown done once it ended: the job's last flush used to write that 50% back onto
the finished stage, so the job read 100% while its eval read 50% (issue 47)."""
from __future__ import annotations

import pytest

from fardp import pipeline
from lab_helpers import Lab

HALF = "half_progress"


def half(spec, workdir, hooks, cfg) -> dict:
    hooks.on_progress(0.5, "eval trial 1/2 (the other resumed)")
    return {}


@pytest.fixture
def lab(db_url, tmp_path):
    return Lab(db_url, tmp_path, progress_flush_s=0.0)


def test_a_finished_last_stage_reads_done_whatever_it_reported_last(lab, monkeypatch):
    from backend.worker.runner import run_job_attempt

    monkeypatch.setitem(pipeline.STAGES, HALF, f"{__name__}:{half.__name__}")
    job_id = lab.post("/jobs", {"task": "dual_button_press", "stages": [HALF]}).json()["id"]
    assert run_job_attempt(lab.settings, job_id, 1) == "succeeded"
    job = lab.get(f"/jobs/{job_id}").json()
    assert job["progress"] == 1.0 and [(s["status"], s["progress"]) for s in job["stages"]] == [("succeeded", 1.0)]
