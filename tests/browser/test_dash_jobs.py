"""Jobs from the browser: the launch form shows the server's message next to the bad field, a
viewer is not offered what it may not do, and a job launched from the form is watched live to
success through a real Celery worker, then its trials are opened."""
from __future__ import annotations

import pytest

from lab_dash import trial_payload
from lab_server import LiveServer
from test_lab_jobs import broker, lab, queue, workers  # noqa: F401 (fixtures)
from test_lab_pipeline import run_once_on_the_embedded_broker

from fardp import pipeline

pytestmark = pytest.mark.browser


def _open_form(dash_url, page):
    page.goto(f"{dash_url}/jobs")
    page.wait_for_selector("body[data-ready=true]")
    page.wait_for_function("() => document.getElementById('config-preview').textContent.length > 0")


def test_bad_form_values_show_the_server_message_next_to_the_field(dash, page):
    dash.sign_in(page, "annotator")
    _open_form(dash.url, page)
    page.fill('textarea[name="overrides"]', "demos.episodez=3")
    page.click("#job-form button[type=submit]")
    slot = page.wait_for_selector('[data-error-for="overrides"]:not(:empty)')
    assert "demos.episodez" in slot.text_content() and "valid keys under demos" in slot.text_content()
    assert page.get_attribute('textarea[name="overrides"]', "aria-invalid") == "true"
    page.fill('textarea[name="overrides"]', "")
    for box in page.query_selector_all('input[name="stages"]'):
        box.uncheck()
    page.click("#job-form button[type=submit]")
    slot = page.wait_for_selector('[data-error-for="stages"]:not(:empty)')
    assert "stages" in slot.text_content()
    assert page.text_content('[data-error-for="overrides"]') == ""
    assert dash.lab.get("/jobs").json()["total"] == 0
    assert "stage1.optim.steps=" in page.text_content("#config-preview")  # keys of the chosen preset


def test_a_viewer_is_not_offered_launch_cancel_retry_or_annotation(dash, page):
    trial_id = dash.upload(trial_payload(source="real"))
    job_id = dash.lab.post("/jobs", {"task": "dual_button_press", "stages": ["demos"]}).json()["id"]
    dash.sign_in(page, "viewer")
    page.goto(f"{dash.url}/jobs")
    page.wait_for_selector("body[data-ready=true]")
    assert page.is_hidden("#job-form")
    assert page.is_visible(f'#job-table tr[data-job-id="{job_id}"]')
    page.goto(f"{dash.url}/jobs/{job_id}")
    page.wait_for_selector("#job-root[data-ready=true]")
    assert page.is_hidden("#cancel") and page.is_hidden("#retry")
    page.goto(f"{dash.url}/trials/{trial_id}")
    page.wait_for_selector("#trial-root[data-ready=true]")
    assert page.is_hidden("#annotation-form")
    page.keyboard.press("f")
    page.keyboard.press("Enter")
    assert dash.lab.get(f"/trials/{trial_id}/annotations").json() == []


@pytest.fixture
def live(lab):  # noqa: F811 (the service tests' lab with a real dispatcher)
    with LiveServer(lab.app) as server:
        yield server


def _sign_in(page, url, token):
    page.goto(f"{url}/login")
    page.fill("#token", token)
    page.click("#login-form button[type=submit]")
    page.wait_for_url(f"{url}/results")


def _launch_and_watch(lab, live, page, chromium, stages, timeout_ms, overrides=()):  # noqa: F811
    """Launch from the form, follow the job page to success without a reload, open its trials."""
    _sign_in(page, live.url, lab.tokens["annotator"])
    _open_form(live.url, page)
    page.select_option('select[name="task"]', "dual_button_press")
    page.select_option('select[name="method"]', "fardp")
    page.select_option('select[name="preset"]', "tiny")
    # the stand-in stage is not in the form's list (it exists only in the tests): add it
    page.evaluate("""(stages) => {
        const box = document.getElementById('stage-choices');
        for (const s of stages) if (!box.querySelector(`input[value="${s}"]`))
            box.insertAdjacentHTML('beforeend', `<label><input type=checkbox name=stages value="${s}"> ${s}</label>`);
        for (const input of box.querySelectorAll('input')) input.checked = stages.includes(input.value);
    }""", stages)
    page.fill('textarea[name="overrides"]', "\n".join(overrides))
    listing = chromium.new_page()  # a second tab on the job list watches the status change live
    _sign_in(listing, live.url, lab.tokens["viewer"])
    listing.goto(f"{live.url}/jobs")
    listing.wait_for_selector("body[data-ready=true]")
    page.click("#job-form button[type=submit]")
    page.wait_for_url(f"{live.url}/jobs/*")
    job_id = int(page.url.rsplit("/", 1)[1])
    page.wait_for_selector("#job-root[data-ready=true]")
    page.evaluate("() => { window.sameDocument = true; }")  # gone if the page reloads
    try:
        page.wait_for_selector('#job-root[data-status="succeeded"]', timeout=timeout_ms)
    except Exception as exc:  # say where it stuck: the job as the API sees it, the page, the worker's log
        raise AssertionError(_stuck_report(lab, page, job_id)) from exc
    assert page.evaluate("() => window.sameDocument === true")
    listing.wait_for_selector(f'#job-table tr[data-job-id="{job_id}"][data-status="succeeded"]', timeout=30_000)
    listing.close()
    assert page.text_content("#job-progress-bar") == "" and "100.0%" in page.text_content("#job-message")
    page.wait_for_function("() => document.querySelectorAll('#checkpoint-table tbody tr').length > 0")
    page.wait_for_function("() => (document.getElementById('loss-plot').data || []).length > 0")
    page.click("#job-trials")
    page.wait_for_url(f"{live.url}/trials?job_id={job_id}")
    total = lab.get(f"/trials?job_id={job_id}").json()["total"]
    assert total > 0
    page.wait_for_function(f"() => document.querySelectorAll('#trial-table tbody tr').length === {min(total, 50)}")
    page.click("#trial-table tbody tr a")
    page.wait_for_selector("#trial-root[data-ready=true]")
    return job_id


def _stuck_report(lab, page, job_id) -> str:
    import json
    from pathlib import Path

    job = lab.get(f"/jobs/{job_id}").json()
    log = Path(lab.settings.data_dir) / "worker.log"
    return (f"job {job_id} never showed as succeeded on its page.\nAPI: {json.dumps(job)[:1500]}\n"
            f"page: data-status={page.get_attribute('#job-root', 'data-status')!r} "
            f"message={page.text_content('#job-message')!r}\n"
            f"worker log tail:\n{log.read_text()[-3000:] if log.exists() else '(none)'}")


def test_launch_a_stand_in_job_and_watch_it_succeed(lab, live, workers, page, chromium):  # noqa: F811
    """The job machinery end to end with the quick stand-in stage (the tiny pipeline is below)."""
    if lab.settings.resolved_broker_url.startswith("redis"):
        pytest.skip("the browser flow runs once, on the embedded broker")
    workers(LAB_TEST_STEPS="20", LAB_TEST_SLEEP="0.1")
    _launch_and_watch(lab, live, page, chromium, ["train_test"], timeout_ms=300_000)


@pytest.mark.slow
def test_launch_the_tiny_pipeline_from_the_form(lab, live, workers, page, chromium):  # noqa: F811
    run_once_on_the_embedded_broker(lab, "the full pipeline runs once, on the embedded broker")
    workers(MUJOCO_GL="egl")
    # every real stage on the tiny preset; fewer optimiser steps and one eval trial keep it near a minute
    overrides = ["stage1.steps=30", "stage3.optim.steps=20", "eval.trials=1"]
    job_id = _launch_and_watch(lab, live, page, chromium, list(pipeline.STAGE_ORDER), timeout_ms=600_000,
                               overrides=overrides)
    job = lab.get(f"/jobs/{job_id}").json()
    assert [s["status"] for s in job["stages"]] == ["succeeded"] * 5
    assert job["overrides"] == overrides and job["config"]["eval"]["trials"] == 1
    detail = lab.get(f"/trials/{lab.get(f'/trials?job_id={job_id}').json()['items'][0]['id']}").json()
    assert {"tcp_x", "sigma", "mode", "fx"} <= {c["channel"] for c in detail["channels"]}  # what the pages plot


def test_a_change_during_a_refresh_in_flight_still_reaches_the_job_page(dash, page):
    """The job's last change can arrive while the page is still fetching the state before it; that
    event must lead to one more fetch, not be dropped (the page then sat on "running" for good)."""
    import time

    from sqlalchemy import update

    from backend.db import utcnow
    from backend.jobs.models import Job

    job_id = dash.lab.post("/jobs", {"task": "dual_button_press", "stages": ["demos"]}).json()["id"]

    def set_status(status):
        with dash.lab.app.state.session_factory() as s:
            s.execute(update(Job).where(Job.id == job_id).values(status=status, message=status, updated_at=utcnow()))
            s.commit()

    dash.sign_in(page, "viewer")
    page.goto(f"{dash.url}/jobs/{job_id}")
    page.wait_for_selector('#job-root[data-ready=true][data-status="queued"]')
    held = []

    def hold_one_answer(route):
        """Answer the job fetch with the state at request time, but only after the job has moved on."""
        if held:
            return route.continue_()
        held.append(route.request.url)
        response = route.fetch()  # the server has read the job: still "running"
        set_status("succeeded")   # the final change lands while this answer is in flight
        time.sleep(1.0)           # the "succeeded" event reaches the page during this second
        route.fulfill(response=response)

    page.route(f"**/api/v1/jobs/{job_id}", hold_one_answer)
    set_status("running")  # its event starts the refresh that is held above
    page.wait_for_selector('#job-root[data-status="succeeded"]', timeout=15_000)
    assert held, "the refresh was never intercepted: the test did not exercise the race"
