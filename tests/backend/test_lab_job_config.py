"""A job runs the config resolved when it was submitted (the job row's), once for all its stages, even when
the preset file changes before the worker starts it (issue 24)."""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from fardp import pipeline
from lab_helpers import Lab

PROBE = "config_probe"


def probe(spec, workdir, hooks, cfg) -> dict:
    """A stage that reports the config it was handed."""
    return {"eval_trials": cfg.eval.trials, "stage1_steps": cfg.stage1.optim.steps}


@pytest.fixture
def lab(db_url, tmp_path):
    return Lab(db_url, tmp_path, events_poll_s=0.05, progress_flush_s=0.0)


def test_a_job_runs_the_config_stored_at_submit_not_the_preset_file_of_now(lab, monkeypatch, tmp_path):
    import fardp.config
    from backend.worker.runner import run_job_attempt

    monkeypatch.setitem(pipeline.STAGES, PROBE, f"{__name__}:{probe.__name__}")
    r = lab.post("/jobs", {"task": "dual_button_press", "preset": "tiny", "stages": [PROBE],
                           "overrides": ["stage1.steps=7"]})  # an old key: stored as stage1.optim.steps
    assert r.status_code == 201, r.text
    job_id = r.json()["id"]
    assert lab.get(f"/jobs/{job_id}").json()["config"]["stage1"]["optim"]["steps"] == 7
    edited = tmp_path / "presets"  # the preset is edited between submit and run
    edited.mkdir()
    (edited / "tiny.yaml").write_text((fardp.config.PRESET_DIR / "tiny.yaml").read_text()
                                      .replace("trials: 2", "trials: 9"))
    monkeypatch.setattr(fardp.config, "PRESET_DIR", edited)
    assert run_job_attempt(lab.settings, job_id, 1) == "succeeded"
    job = lab.get(f"/jobs/{job_id}").json()
    result = {k: v for k, v in job["stages"][0]["result"].items() if k != "provenance"}  # the lineage's
    assert result == {"eval_trials": 2, "stage1_steps": 7}
    from backend.jobs.models import Job

    with lab.app.state.session_factory() as s:
        workdir = Path(s.get(Job, job_id).workdir)
    written = yaml.safe_load((workdir / "config.yaml").read_text())  # RUN/config.yaml: what the stages ran with
    assert written["eval"]["trials"] == 2 and written["stage1"]["optim"]["steps"] == 7
