"""Experiments from the browser: a 2 x 2 grid is created in the form, launched, and its page shows one job per
cell (queued through the job service; the test lab's NullDispatcher stands in for the broker, so nothing
trains). A job is then moved into another experiment from its page."""
from __future__ import annotations

import pytest

pytestmark = pytest.mark.browser


def test_launch_a_2x2_grid_and_see_its_4_jobs(dash, page):
    dash.sign_in(page, "annotator")
    page.goto(f"{dash.url}/experiments")
    page.wait_for_selector("body[data-ready=true]")
    page.fill('input[name="name"]', "tau sweep")
    page.fill('textarea[name="description"]', "does a lower tau help on the button?")
    for box in page.query_selector_all('input[name="methods"]'):
        box.uncheck()
    page.check('input[name="methods"][value="fardp"]')
    page.check('input[name="methods"][value="dp"]')
    page.check('input[name="tasks"][value="dual_button_press"]')
    page.check('input[name="tasks"][value="dual_switch_toggle"]')
    page.fill('textarea[name="override_sets"]', "stage1.optim.steps=10; stage2.tau=1.0")
    page.fill('input[name="trials"]', "5")
    page.select_option('select[name="seed_block"]', "calibration")
    page.click("#experiment-form button[type=submit]")
    page.wait_for_url(f"{dash.url}/experiments/*")
    exp_id = int(page.url.rsplit("/", 1)[1])
    page.wait_for_selector("#experiment-root[data-ready=true]")
    assert page.text_content("#grid-counts").startswith("4 cells: 4 not launched")
    assert dash.lab.get("/jobs").json()["total"] == 0

    page.click("#launch")
    page.wait_for_selector('#experiment-root[data-launched="true"]')
    cells = page.query_selector_all("#grid-table td.grid-cell")
    assert len(cells) == 4
    job_ids = sorted(int(c.get_attribute("data-job-id")) for c in cells)
    assert [c.get_attribute("data-status") for c in cells] == ["queued"] * 4
    assert page.text_content("#grid-counts") == "4 cells: 4 queued"
    assert page.is_hidden("#launch")
    jobs = dash.lab.get(f"/jobs?experiment_id={exp_id}").json()["items"]
    assert sorted(j["id"] for j in jobs) == job_ids
    assert sorted((j["method"], j["task"]) for j in jobs) == sorted(
        (m, t) for m in ("dp", "fardp") for t in ("dual_button_press", "dual_switch_toggle"))
    for j in jobs:  # every cell evaluates the same seeds: the calibration block's first 5
        detail = dash.lab.get(f"/jobs/{j['id']}").json()
        assert detail["config"]["eval"]["trials"] == 5 and detail["config"]["eval"]["seed_start"] == 20000
        assert detail["config"]["stage2"]["tau"] == 1.0 and detail["launched_by"] == "annotator-user"
    assert sorted(job_id for job_id, _ in dash.lab.dispatcher.sent) == job_ids  # one job per cell queued

    # a cell's job page names who launched it and moves it into another experiment
    other = dash.lab.post("/experiments", {"name": "keepers"}).json()["id"]
    page.goto(f"{dash.url}/jobs/{job_ids[0]}")
    page.wait_for_selector("#job-root[data-ready=true]")
    assert "annotator-user" in page.text_content("#job-facts")
    page.select_option("#move-experiment", str(other))
    page.click("#move")
    page.wait_for_function(f"() => document.querySelector('#job-facts').textContent.includes('experiment{other}')")
    assert dash.lab.get(f"/jobs/{job_ids[0]}").json()["experiment_id"] == other
    page.goto(f"{dash.url}/experiments/{exp_id}")
    page.wait_for_selector("#experiment-root[data-ready=true]")
    assert page.text_content("#grid-counts") == "4 cells: 3 queued, 1 no job"
    assert page.js_errors == []
