"""The real pipeline through a real worker: demos -> stage1 -> stage2 -> stage3 -> eval on the
``tiny`` preset, from queued to succeeded, with its checkpoints registered and its trials stored.

Needs the real stages (``fardp.rigs.demos``, ``fardp.training.stage1/2/3``, ``fardp.eval.evaluate``):
it skips naming any that is missing. About two minutes on 2 busy cores.
"""
from __future__ import annotations

import importlib.util

import pytest

from fardp import pipeline
from test_lab_jobs import _checkpoints_are_whole, wait_for
from test_lab_jobs import broker, lab, queue, workers  # noqa: F401 (fixtures)


def _missing_stages() -> list[str]:
    missing = []
    for stage in pipeline.STAGE_ORDER:
        module = pipeline.STAGES[stage].partition(":")[0]
        try:
            found = importlib.util.find_spec(module) is not None
        except ModuleNotFoundError:
            found = False
        if not found:
            missing.append(module)
    return missing


def run_once_on_the_embedded_broker(lab, why: str) -> None:
    """The skips every real-pipeline test shares: the pipeline's stage modules must exist, and the (slow) real
    pipeline runs once per suite, on the embedded broker; ``why`` says what covers the Redis variant."""
    missing = _missing_stages()
    if missing:
        pytest.skip(f"real pipeline stages not merged yet (missing: {', '.join(missing)})")
    if lab.settings.resolved_broker_url.startswith("redis"):
        pytest.skip(why)


@pytest.mark.slow
def test_tiny_pipeline_job_through_a_real_worker(lab, workers):  # noqa: F811
    run_once_on_the_embedded_broker(
        lab, "the full pipeline runs once, on the embedded broker; Redis delivery is covered by test_lab_jobs")
    workers(MUJOCO_GL="egl")
    # runtime.tau: a run-time setting, resolved once for the job and handed to the eval stage's policy; it must
    # reach the trials although Stage 2, earlier in the same job, stores its own tau (3.5) in stage2.pt
    r = lab.post("/jobs", {"task": "dual_button_press", "method": "fardp", "preset": "tiny",
                           "stages": list(pipeline.STAGE_ORDER), "overrides": ["runtime.tau=8"]})
    assert r.status_code == 201, r.text
    job_id = r.json()["id"]
    job = wait_for(lab, job_id, lambda j: j["status"] not in ("queued", "running"), timeout=900,
                   what="the tiny pipeline")
    assert job["status"] == "succeeded", (job["message"], lab.get(f"/jobs/{job_id}").json()["error"])
    assert [s["status"] for s in job["stages"]] == ["succeeded"] * 5
    rows = _checkpoints_are_whole(lab, job_id, stand_in=False)
    assert {"stage1", "stage2", "stage3"} <= {r.stage for r in rows}, [r.stage for r in rows]
    by_id = {r.id: r for r in rows}
    for r in rows:
        if r.stage in ("stage2", "stage3"):  # lineage: both start from a Stage 1 checkpoint
            assert r.parent_id is not None and by_id[r.parent_id].stage == "stage1", (r.stage, r.meta)
    trials = lab.get(f"/trials?job_id={job_id}&limit=500").json()
    assert trials["total"] > 0
    detail = lab.get(f"/trials/{trials['items'][0]['id']}").json()
    assert detail["channels"], "eval trials are stored with their traces"
    assert detail["info"]["tau"] == 8.0 and detail["config"]["runtime"]["tau"] == 8.0
    ch = detail["channels"][0]["channel"]
    assert lab.get(f"/trials/{detail['id']}/traces/{ch}?points=100").json()["n"] > 0
    summary = lab.get(f"/results/summary?job_id={job_id}").json()
    assert summary["rates"][0]["n"] == trials["total"]
    # the eval stage's trials carry the resolved config they ran under: the job's config key, so they group with it
    assert job["config_key"] and {t["config_key"] for t in trials["items"]} == {job["config_key"]}
    assert summary["rates"][0]["config_keys"] == [job["config_key"]]
