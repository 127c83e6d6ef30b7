"""Job hygiene in the browser: the form lists every bad override at once, each naming its key; a skipped stage
shows as skipped; cancel asks for confirmation; the job page names who launched the job."""
from __future__ import annotations

import pytest

pytestmark = pytest.mark.browser


def test_the_form_lists_every_bad_override(dash, page):
    dash.sign_in(page, "annotator")
    page.goto(f"{dash.url}/jobs")
    page.wait_for_selector("body[data-ready=true]")
    page.wait_for_function("() => document.getElementById('config-preview').textContent.length > 0")
    page.fill('textarea[name="overrides"]', "eval.trials=-5\nstage1.lr=0\nstage1.steps=20")
    page.click("#job-form button[type=submit]")
    page.wait_for_selector('[data-error-for="overrides"] li')
    keys = page.eval_on_selector_all('[data-error-for="overrides"] li', "xs => xs.map(x => x.dataset.key)")
    assert keys == ["eval.trials", "stage1.optim.lr"]  # an old key is named as the key it stands for
    assert "eval.trials must be >= 0" in page.text_content('[data-error-for="overrides"]')
    assert dash.lab.get("/jobs").json()["total"] == 0


def test_skipped_stage_cancel_confirmation_and_launcher(dash, page):
    from backend.worker.runner import run_job_attempt

    done = dash.lab.post("/jobs", {"task": "dual_button_press", "method": "dp", "stages": ["stage2"]}).json()["id"]
    assert run_job_attempt(dash.lab.settings, done, 1) == "succeeded"
    queued = dash.lab.post("/jobs", {"task": "dual_button_press", "stages": ["demos"]}).json()["id"]
    dash.sign_in(page, "annotator")
    page.goto(f"{dash.url}/jobs/{done}")
    page.wait_for_selector("#job-root[data-ready=true]")
    badge = page.wait_for_selector('#stage-table tr[data-stage="stage2"] .badge')
    assert badge.text_content() == "skipped" and "has no stage2" in badge.get_attribute("title")

    page.goto(f"{dash.url}/jobs/{queued}")
    page.wait_for_selector('#job-root[data-ready=true][data-status="queued"]')
    assert "launched byannotator-user" in page.text_content("#job-facts")
    page.click("#cancel")
    assert page.is_visible("#cancel-confirm")
    page.click("#cancel-no")  # changed my mind: nothing happens
    assert page.is_hidden("#cancel-confirm")
    assert dash.lab.get(f"/jobs/{queued}").json()["status"] == "queued"
    page.click("#cancel")
    page.click("#cancel-yes")
    page.wait_for_selector('#job-root[data-status="cancelled"]')
    assert dash.lab.get(f"/jobs/{queued}").json()["status"] == "cancelled"
    assert page.js_errors == []
