"""Every bad override set of a grid is reported at once, each naming its set (and its key), not only the first
(issue 47); a grid cell's progress carries its job's success k/n with the Wilson interval."""
from __future__ import annotations

import pytest

from lab_helpers import Lab, trial

GRID = {"methods": ["fardp"], "tasks": ["dual_button_press"], "trials": 3, "seed_block": "development",
        "stages": ["demos", "stage1", "stage2", "stage3", "eval"]}


@pytest.fixture
def lab(db_url, tmp_path):
    return Lab(db_url, tmp_path)


def test_every_bad_override_set_is_reported_with_its_set_and_key(lab):
    sets = [["demos.episodez=3"], [], ["stage1.optim.lr=-1", "eval.trials=x"], ["stage2.tau=1.0"]]
    r = lab.post("/experiments", {"name": "x", "grid": {**GRID, "override_sets": sets}})
    body = r.json()
    assert r.status_code == 422 and body["field"] == "grid.override_sets", body
    assert "grid.override_sets[0]: " in body["detail"] and "grid.override_sets[2]: " in body["detail"]
    assert sorted((e["set"], e["override"]) for e in body["errors"]) == [(0, 0), (2, 0), (2, 1)]
    assert {e["key"] for e in body["errors"] if e["set"] == 2} == {"stage1.optim.lr", "eval.trials"}
    assert lab.get("/experiments").json()["total"] == 0


def test_a_grid_cell_shows_its_jobs_success_with_the_wilson_interval(lab):
    from fardp.eval.stats import wilson

    exp = lab.post("/experiments", {"name": "g", "grid": {**GRID, "override_sets": [[]]}}).json()
    lab.post(f"/experiments/{exp['id']}/launch")
    cell = lab.get(f"/experiments/{exp['id']}/grid").json()["cells"][0]
    assert cell["result"] is None  # no trial yet
    for seed, outcome in enumerate(["success", "success", "failure", "aborted"]):
        assert lab.post("/trials", trial(outcome=outcome, seed=seed, job_id=cell["job_id"])).status_code == 201
    result = lab.get(f"/experiments/{exp['id']}/grid").json()["cells"][0]["result"]
    lo, hi = wilson(2, 3)
    assert (result["k"], result["n"], result["aborted"]) == (2, 3, 1)
    assert result["ci_low"] == pytest.approx(lo) and result["ci_high"] == pytest.approx(hi)
