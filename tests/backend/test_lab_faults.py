"""Issue 23, faults: a diverged stage fails cleanly with valid JSON everywhere, non-finite overrides are
refused at submit, a poison trial does not block the robot's upload queue, a re-upload of a uid with other
content is a 409, and oversized raw trace reads are paged."""
from __future__ import annotations

import json

import pytest

from fardp import pipeline
from lab_helpers import Lab, trial
from lab_stages import DIVERGE_REF, DIVERGE_STAGE


@pytest.fixture
def lab(db_url, tmp_path):
    return Lab(db_url, tmp_path, events_poll_s=0.05, progress_flush_s=0.0)


@pytest.fixture
def diverge_stage():
    pipeline.STAGES.setdefault(DIVERGE_STAGE, DIVERGE_REF)
    yield DIVERGE_STAGE
    pipeline.STAGES.pop(DIVERGE_STAGE, None)


def _strict(text: str):
    """json.loads that refuses NaN/Infinity, as a browser's JSON.parse does."""
    def refuse(name):
        raise ValueError(f"not JSON: {name}")
    return json.loads(text, parse_constant=refuse)


# -- 12. a diverged training job --------------------------------------------------------------------------
def test_a_non_finite_loss_fails_the_job_cleanly(lab, diverge_stage):
    from backend.worker.runner import run_job_attempt

    r = lab.post("/jobs", {"task": "dual_button_press", "stages": [diverge_stage]})
    assert r.status_code == 201, r.text
    job_id = r.json()["id"]
    feed = {"token": lab.tokens["viewer"], "job_id": job_id, "timeout_s": 30, "max_events": 1}
    with lab.client.stream("GET", "/api/v1/events", params=feed) as stream:
        assert run_job_attempt(lab.settings, job_id, 1) == "failed"
        text = "".join(stream.iter_text())
    r = lab.get(f"/jobs/{job_id}")
    assert r.status_code == 200, r.text
    job = _strict(r.text)
    assert job["status"] == "failed" and "loss became non-finite at step 2" in job["message"], job["message"]
    assert job["stages"][0]["status"] == "failed"
    # the NaN the stage reported is stored and served as null, on SQLite and PostgreSQL alike
    first = job["metrics_history"][0]
    assert first["loss"] is None and first["grad_norm"] is None
    data = [line[len("data: "):] for line in text.splitlines() if line.startswith("data: ")]
    assert data and all(_strict(d) for d in data)


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "1e999", ".nan"])
def test_non_finite_overrides_are_refused_at_submit(lab, value):
    r = lab.post("/jobs", {"task": "dual_button_press", "overrides": [f"stage1.lr={value}"], "stages": ["stage1"]})
    assert r.status_code == 422, r.text
    assert r.json()["field"] == "overrides" and "stage1.lr" in r.json()["detail"]
    assert lab.get("/jobs").json()["total"] == 0 and lab.dispatcher.sent == []


def test_run_loop_stops_at_the_first_non_finite_loss():
    import torch

    from fardp.training.config import OptimConfig
    from fardp.training.loop import NonFiniteLoss, make_state, run_loop

    model = torch.nn.Linear(2, 1)
    state = make_state(model, OptimConfig(steps=10, warmup_steps=0, threads=1),
                       params=[{"params": list(model.parameters())}])
    losses = iter([1.0, 0.5, float("nan"), 0.1])
    saved = []

    def loss_fn(st):
        return model(torch.ones(1, 2)).sum() * 0 + next(losses), {}

    with pytest.raises(NonFiniteLoss, match="loss became non-finite at step 3"):
        run_loop(state, state_cfg := OptimConfig(steps=10, warmup_steps=0, threads=1, ckpt_every=1), loss_fn,
                 lambda st: saved.append(st.step), show_progress=False)
    assert saved == [1, 2] and state.step == 2  # the NaN step never reached the weights or a checkpoint
    assert all(torch.isfinite(p).all() for p in model.parameters())
