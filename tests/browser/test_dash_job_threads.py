"""The job page's stage table shows the torch threads each stage ran with (issue 46, fardp.threads)."""
from __future__ import annotations

import pytest

from lab_stages import THREADS_REF, THREADS_STAGE

pytestmark = pytest.mark.browser


def test_the_stage_table_shows_the_threads_a_stage_ran_with(dash, page, monkeypatch):
    from backend.worker.runner import run_job_attempt
    from fardp import pipeline, threads

    monkeypatch.setitem(pipeline.STAGES, THREADS_STAGE, THREADS_REF)
    monkeypatch.setenv("LAB_TEST_THREADS", "2")
    job = dash.lab.post("/jobs", {"task": "dual_button_press", "stages": [THREADS_STAGE]}).json()["id"]
    assert run_job_attempt(dash.lab.settings, job, 1) == "succeeded"
    dash.sign_in(page, "viewer")
    page.goto(f"{dash.url}/jobs/{job}")
    page.wait_for_selector("#job-root[data-ready=true]")
    cell = page.wait_for_selector(f'#stage-table tr[data-stage="{THREADS_STAGE}"] td.stage-threads')
    assert cell.text_content() == str(threads.threads_for(2))
    assert page.js_errors == []
