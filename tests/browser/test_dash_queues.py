"""Queues per machine kind on the job page: a queued job whose queue no live worker serves says so (instead of
waiting silently), and once a worker of that kind beats, the line goes; a stage row names its queue and worker."""
from __future__ import annotations

import os
import socket

import pytest

pytestmark = pytest.mark.browser


def test_the_job_page_says_when_no_live_worker_serves_the_queue(dash, page):
    from backend.jobs import presence
    from backend.worker.runner import run_job_attempt

    done = dash.lab.post("/jobs", {"task": "dual_button_press", "method": "dp", "stages": ["stage2"]}).json()["id"]
    assert run_job_attempt(dash.lab.settings, done, 1) == "succeeded"
    waiting = dash.lab.post("/jobs", {"task": "dual_button_press", "stages": ["demos"], "queue": "gpu"}).json()["id"]
    dash.sign_in(page, "viewer")
    page.goto(f"{dash.url}/jobs/{waiting}")
    page.wait_for_selector('#job-root[data-ready=true][data-status="queued"]')
    note = page.wait_for_selector("#queue-unserved")
    assert "no live worker serves this queue" in note.text_content() and "--queues gpu" in note.text_content()

    with dash.lab.app.state.session_factory() as s:  # a gpu worker starts beating
        presence.beat(s, "gpu-box:1", "gpu-box", ["gpu"], dash.lab.settings)
    page.reload()
    page.wait_for_selector('#job-root[data-ready=true][data-status="queued"]')
    assert page.query_selector("#queue-unserved") is None and "gpu" in page.text_content("#job-facts")

    page.goto(f"{dash.url}/jobs/{done}")
    page.wait_for_selector("#job-root[data-ready=true]")
    host = page.text_content('#stage-table tr[data-stage="stage2"] .stage-host')
    assert host == f"{socket.gethostname()}:{os.getpid()}"  # run in this process by run_job_attempt
