"""Experiment grids through the API: the grid is checked whole before it is stored, launching queues one job per
cell once (a second launch queues nothing), and moving a job takes its trials along."""
from __future__ import annotations

import pytest

from lab_helpers import Lab, trial

GRID = {"methods": ["fardp", "dp"], "tasks": ["dual_button_press"], "override_sets": [[], ["stage2.tau=1.0"]],
        "trials": 3, "seed_block": "development",
        "stages": ["demos", "stage1", "stage2", "stage3", "eval"]}


@pytest.fixture
def lab(db_url, tmp_path):
    return Lab(db_url, tmp_path)


@pytest.mark.parametrize("change, field, words", [
    ({"methods": ["fardp", "nope"]}, "grid.methods", "'nope' is not one of"),
    ({"tasks": ["dual_button_press", "dual_button_press"]}, "grid.tasks", "appears twice"),
    ({"override_sets": [[], ["demos.episodez=3"]]}, "grid.override_sets", "grid.override_sets[1]: overrides"),
    ({"seed_block": "final", "trials": 101}, "grid.trials", "holds 100 seeds"),
    ({"seed_block": "later"}, "grid.seed_block", "not one of"),
    ({"stages": ["eval", "demos"]}, "grid.stages", "pipeline order"),
    # (no stage2.tau in its sets: without stage2 that key would be refused first, as never read)
    ({"stages": ["demos", "eval"], "override_sets": [[]]}, "grid.stages", "eval needs the outputs of stage1"),
    ({"preset": "nope"}, "grid.preset", "nope"),
])
def test_a_bad_grid_is_refused_naming_its_field(lab, change, field, words):
    r = lab.post("/experiments", {"name": "x", "grid": {**GRID, **change}})
    assert r.status_code == 422, r.text
    assert r.json()["field"] == field and words in r.json()["detail"]
    assert lab.get("/experiments").json()["total"] == 0


def test_launch_queues_one_job_per_cell_once(lab):
    exp = lab.post("/experiments", {"name": "sweep", "grid": GRID}).json()
    assert lab.get(f"/experiments/{exp['id']}/grid").json()["counts"] == {"not launched": 4}
    r = lab.post(f"/experiments/{exp['id']}/launch")
    assert r.status_code == 200, r.text
    cells = r.json()["cells"]
    assert [(c["method"], c["override_set"], c["status"]) for c in cells] == [
        ("fardp", 0, "queued"), ("fardp", 1, "queued"), ("dp", 0, "queued"), ("dp", 1, "queued")]
    job = lab.get(f"/jobs/{cells[1]['job_id']}").json()
    assert job["overrides"] == ["stage2.tau=1.0", "eval.trials=3", "eval.seed_start=10000"]
    assert job["grid_cell"] == {"method": "fardp", "task": "dual_button_press", "override_set": 1}
    assert len(lab.dispatcher.sent) == 4
    again = lab.post(f"/experiments/{exp['id']}/launch")  # a double click or a retried request: nothing new
    assert again.status_code == 200 and [c["job_id"] for c in again.json()["cells"]] == [c["job_id"] for c in cells]
    plain = lab.post("/experiments", {"name": "plain"}).json()
    assert lab.post(f"/experiments/{plain['id']}/launch").status_code == 409
    assert len(lab.dispatcher.sent) == 4


def test_moving_a_job_moves_its_trials(lab):
    a = lab.post("/experiments", {"name": "a"}).json()["id"]
    job = lab.post("/jobs", {"task": "dual_button_press", "stages": ["demos"]}).json()["id"]
    lab.post("/trials", trial(job_id=job))
    r = lab.post(f"/jobs/{job}/move", {"experiment_id": a})
    assert r.status_code == 200 and r.json()["experiment_id"] == a
    assert lab.get(f"/trials?experiment_id={a}").json()["total"] == 1
    assert lab.get(f"/experiments/{a}/grid").json()["other_jobs"] == [job]
    assert lab.post(f"/jobs/{job}/move", {"experiment_id": 999}).status_code == 422
    assert lab.post(f"/jobs/{job}/move", {"experiment_id": None}).json()["experiment_id"] is None
    assert lab.get(f"/trials?experiment_id={a}").json()["total"] == 0
    assert lab.post(f"/jobs/{job}/move", {"experiment_id": a}, role="viewer").status_code == 403


def test_compare_experiments_never_pools_methods_or_override_sets(lab):
    exp = lab.post("/experiments", {"name": "sweep", "grid": GRID}).json()["id"]
    cells = lab.post(f"/experiments/{exp}/launch").json()["cells"]
    for i, c in enumerate(cells):  # cell i succeeds on i of its 3 seeds
        for seed in range(3):
            lab.post("/trials", trial(method=c["method"], job_id=c["job_id"], experiment_id=exp, seed=seed,
                                      outcome="success" if seed < i else "failure"))
    other = lab.post("/experiments", {"name": "baseline"}).json()["id"]
    job = lab.post("/jobs", {"task": "dual_button_press", "stages": ["demos"], "experiment_id": other}).json()["id"]
    lab.post("/trials", trial(job_id=job, experiment_id=other, seed=0))
    data = lab.get(f"/compare?experiments={exp},{other}").json()
    assert [g["label"] for g in data["groups"]] == [
        "sweep · dp · set #1", "sweep · dp · set #2", "sweep · fardp · set #1", "sweep · fardp · set #2", "baseline · fardp"]
    assert [(c["k"], c["n"]) for c in data["success"][0]["cells"]] == [(2, 3), (3, 3), (0, 3), (1, 3), (1, 1)]
    assert {d["key"] for d in data["config_diff"]} >= {"methods", "override_sets"}  # the grids differ
    pair = next(t for t in data["tests"] if (t["a"], t["b"]) == (0, 1))
    assert pair["mcnemar"]["n"] == 3 and pair["mcnemar"]["only_b"] == 1
