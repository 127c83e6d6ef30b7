"""Issue 43: overrides that size a job's work or memory are bounded at submit (a 422 naming the key, from the
one table ``backend.jobs.overrides.RANGES``), in a single job and in a grid's override sets alike, and an
override of 5,001 digits is a 4xx, never a 500."""
from __future__ import annotations

import pytest

from lab_helpers import Lab


@pytest.fixture
def lab(sqlite_url, tmp_path):
    return Lab(sqlite_url, tmp_path)


HUGE = [
    ("eval.trials=1000000000", "eval.trials"),
    ("threads=10000", "stage1.optim.threads"),
    ("runtime.threads=10000", "runtime.threads"),
    ("demos.workers=10000", "demos.workers"),
    ("demos.episodes=100000000", "demos.episodes"),
    ("stage1.optim.batch_size=100000000", "stage1.optim.batch_size"),
    ("stage2.optim.batch_size=100000000", "stage2.optim.batch_size"),
    ("stage1.optim.steps=100000000000", "stage1.optim.steps"),
    ("stage3.optim.steps=100000000000", "stage3.optim.steps"),
    ("model.diffusion.ddim_steps=100000000", "model.diffusion.ddim_steps"),
    ("runtime.h_steps=100000000", "runtime.h_steps"),
    ("model.d_model=100000000", "model.d_model"),
    (f"eval.seed_start={2**63}", "eval.seed_start"),
    (f"eval.seed_start={2**63 - 1}", "eval.seed_start"),  # the trials after it would leave 64 bits
    ("runtime.tau=-1", "runtime.tau"),
    ("runtime.tau=0", "runtime.tau"),
    (f"model.image_token_grid={2**70}", "model.image_token_grid"),
    (f"baselines.dp.n_groups={2**70}", "baselines.dp.n_groups"),  # no rule of its own: 64 bits at most
]


@pytest.mark.parametrize("override,key", HUGE)
def test_resource_sized_overrides_are_refused_at_submit_naming_the_key(lab, override, key):
    r = lab.post("/jobs", {"task": "dual_button_press", "stages": ["demos"], "overrides": [override]})
    assert r.status_code == 422, r.text
    body = r.json()
    assert body["field"] == "overrides" and key in body["detail"] and "must be" in body["detail"]
    assert [e["key"] for e in body["errors"]] == [key] if override != "threads=10000" else \
        {e["key"] for e in body["errors"]} == {f"stage{i}.optim.threads" for i in (1, 2, 3)}
    assert lab.get("/jobs").json()["total"] == 0


def test_the_bounds_leave_every_preset_and_sensible_values_alone(lab):
    ok = ["eval.trials=10000", "threads=8", "demos.workers=16", "demos.episodes=2000",
          "stage1.optim.batch_size=256", "stage1.optim.steps=200000", "eval.seed_start=1000000",
          "runtime.tau=3.5", "eval.seed_start=9223372036854765807"]
    r = lab.post("/jobs", {"task": "dual_button_press", "stages": ["demos"], "overrides": ok})
    assert r.status_code == 201, r.text
    for preset in ("tiny", "cpu-small", "paper"):
        assert lab.post("/jobs", {"task": "dual_button_press", "preset": preset, "stages": ["demos"]}).status_code == 201


@pytest.mark.parametrize("value", ["1" * 5001, "-" + "9" * 5001, "1" * 4000])
def test_an_override_of_thousands_of_digits_is_a_4xx_not_a_500(lab, value):
    for key in ("eval.trials", "model.image_token_grid", "stage1.optim.lr"):
        r = lab.post("/jobs", {"task": "dual_button_press", "stages": ["demos"], "overrides": [f"{key}={value}"]})
        assert r.status_code == 422, r.text[:300]
        assert key in r.json()["detail"] and len(r.text) < 2_000  # the number is not echoed whole
        grid = {"methods": ["fardp"], "tasks": ["dual_button_press"], "override_sets": [[f"{key}={value}"]],
                "trials": 2, "stages": ["demos"]}
        r = lab.post("/experiments", {"name": "g", "grid": grid})
        assert r.status_code == 422, r.text[:300]
        assert r.json()["field"] == "grid.override_sets" and key in r.json()["detail"]


def test_a_grid_override_set_is_bounded_like_a_job(lab):
    grid = {"methods": ["fardp"], "tasks": ["dual_button_press"], "override_sets": [["demos.workers=10000"]],
            "trials": 2, "stages": ["demos"]}
    r = lab.post("/experiments", {"name": "g", "grid": grid})
    assert r.status_code == 422, r.text
    assert "override_sets[0]" in r.json()["detail"] and "demos.workers" in r.json()["detail"]


def test_the_limits_table_in_the_docs_is_the_one_the_code_enforces():
    from pathlib import Path

    from backend.jobs.overrides import limits_markdown

    docs = (Path(__file__).resolve().parents[2] / "docs" / "service" / "security.md").read_text()
    assert limits_markdown() in docs, "regenerate: python -c 'from backend.jobs.overrides import limits_markdown as m; print(m())'"
