"""Job hygiene on the API side: every bad override is reported at once, each naming its key, with ranges
checked; a stage with nothing to do for the method is recorded as skipped, not succeeded; a job names who
launched it."""
from __future__ import annotations

import pytest

from lab_helpers import Lab


@pytest.fixture
def lab(db_url, tmp_path):
    return Lab(db_url, tmp_path)


def test_every_bad_override_is_reported_at_once_naming_its_key(lab):
    # stage1.lr is an old key: it is checked, and named, as the key it stands for today (stage1.optim.lr)
    overrides = ["eval.trials=-5", "stage1.lr=0", "demos.episodez=3", "stage1.optim.steps=many", "stage2.tau=1.0",
                 "model.dropout=1.5"]
    r = lab.post("/jobs", {"task": "dual_button_press", "overrides": overrides})
    assert r.status_code == 422, r.text
    body = r.json()
    assert body["field"] == "overrides"
    assert [(e["override"], e["key"]) for e in body["errors"]] == [
        (0, "eval.trials"), (1, "stage1.optim.lr"), (2, "demos.episodez"), (3, "stage1.optim.steps"),
        (5, "model.dropout")]
    msgs = {e["key"]: e["msg"] for e in body["errors"]}
    assert ">= 0" in msgs["eval.trials"] and "> 0" in msgs["stage1.optim.lr"] and "< 1" in msgs["model.dropout"]
    assert all(m in body["detail"] for m in msgs.values())
    assert lab.get("/jobs").json()["total"] == 0 and lab.dispatcher.sent == []
    # a mapping override is checked key by key too
    r = lab.post("/jobs", {"task": "dual_button_press", "overrides": ["stage1={optim: {steps: -1}}"]})
    assert r.status_code == 422 and r.json()["errors"][0]["key"] == "stage1.optim.steps"
    ok = lab.post("/jobs", {"task": "dual_button_press", "overrides": ["eval.trials=0", "stage2.tau=1.05"]})
    assert ok.status_code == 201, ok.text
    assert ok.json()["launched_by"] == "annotator-user"


def test_a_stage_the_method_does_not_have_is_skipped_not_succeeded(sqlite_url, tmp_path):
    from backend.worker.runner import run_job_attempt

    lab = Lab(sqlite_url, tmp_path)
    job_id = lab.post("/jobs", {"task": "dual_button_press", "method": "dp", "stages": ["stage2"]}).json()["id"]
    assert run_job_attempt(lab.settings, job_id, 1) == "succeeded"
    (stage,) = lab.get(f"/jobs/{job_id}").json()["stages"]
    assert stage["status"] == "skipped" and stage["result"]["skipped"] is True
    assert "has no stage2" in stage["result"]["reason"]
