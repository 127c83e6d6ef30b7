"""Issue 22, a job that builds on an earlier one, from the browser: "Clone and edit" on a finished job's page
opens the launch form pre-filled with it; the eval alone is refused without a source, naming the missing stages;
with from_job and a τ override it runs (a real worker, the real eval on the source's tiny checkpoints) and its
trials record that τ."""
from __future__ import annotations

import pytest

from test_dash_jobs import _sign_in, _stuck_report, live  # noqa: F401 (fixture)
from test_lab_jobs import broker, lab, queue, wait_for, workers  # noqa: F401 (fixtures)
from test_lab_pipeline import run_once_on_the_embedded_broker

pytestmark = pytest.mark.browser

FEW = ["stage1.steps=30", "stage3.optim.steps=20", "eval.trials=1"]  # the tiny preset, quicker still


@pytest.mark.slow
def test_an_eval_only_job_from_job_with_a_tau_override_records_that_tau(lab, live, workers, page):  # noqa: F811
    run_once_on_the_embedded_broker(lab, "the browser flow runs once, on the embedded broker")
    workers(MUJOCO_GL="egl")
    src = lab.post("/jobs", {"task": "dual_button_press", "method": "fardp", "preset": "tiny", "overrides": FEW,
                             "stages": ["demos", "stage1", "stage2", "stage3"]}).json()["id"]
    done = wait_for(lab, src, lambda j: j["status"] not in ("queued", "running"), timeout=900, what="the source")
    assert done["status"] == "succeeded", done["message"]

    _sign_in(page, live.url, lab.tokens["annotator"])
    page.goto(f"{live.url}/jobs/{src}")
    page.wait_for_selector("#job-root[data-ready=true]")
    page.click("#clone")
    page.wait_for_url(f"{live.url}/jobs?clone={src}")
    page.wait_for_selector("#clone-note:not([hidden])")
    assert page.input_value('select[name="preset"]') == "tiny"
    assert page.input_value('textarea[name="overrides"]').splitlines() == FEW
    ticked = page.eval_on_selector_all('input[name="stages"]:checked', "els => els.map(e => e.value)")
    assert ticked == ["demos", "stage1", "stage2", "stage3"]

    # the eval alone: refused without a source, and the form says which stages are missing
    for box in ("demos", "stage1", "stage2", "stage3"):
        page.uncheck(f'input[name="stages"][value="{box}"]')
    page.check('input[name="stages"][value="eval"]')
    page.fill('textarea[name="overrides"]', "\n".join(FEW + ["runtime.tau=8"]))
    page.click("#job-form button[type=submit]")
    slot = page.wait_for_selector('[data-error-for="stages"]:not(:empty)')
    assert "stage1" in slot.text_content() and "from_job" in slot.text_content()

    page.click("#use-source")
    assert page.input_value('input[name="from_job"]') == str(src)
    page.click("#job-form button[type=submit]")
    page.wait_for_url(f"{live.url}/jobs/*")
    job_id = int(page.url.rsplit("/", 1)[1])
    try:
        page.wait_for_selector('#job-root[data-status="succeeded"]', timeout=600_000)
    except Exception as exc:
        raise AssertionError(_stuck_report(lab, page, job_id)) from exc
    job = lab.get(f"/jobs/{job_id}").json()
    assert job["from_job"] == src
    assert [s["status"] for s in job["stages"]] == ["reused"] * 4 + ["succeeded"]

    trials = lab.get(f"/trials?job_id={job_id}").json()
    assert trials["total"] == 1
    detail = lab.get(f"/trials/{trials['items'][0]['id']}").json()
    assert detail["info"]["tau"] == 8.0 and detail["config"]["runtime"]["tau"] == 8.0
    page.click("#job-trials")
    page.wait_for_selector("#trial-table tbody tr a")
    page.click("#trial-table tbody tr a")
    page.wait_for_selector("#trial-root[data-ready=true]")
    # the trial page draws the τ the trial recorded as the σ plot's threshold line
    page.wait_for_function("() => (document.getElementById('trace-plot').data || []).some(d => d.name === 'tau')")
    assert page.evaluate("() => document.getElementById('trace-plot').data.find(d => d.name === 'tau').y[0]") == 8
