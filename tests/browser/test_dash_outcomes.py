"""Issue 47, outcomes where the work is: the results page names the aborted trials it leaves out ("N aborted,
not counted") and the judged view counts real trials; a job page and a grid cell show their success k/n with the
Wilson interval; the jobs list marks the stages a job reused; compare's config diff has the method, the task and
the τ the trials ran with, says why a job that reused its training has no loss curves, and explains a comparison
of one side instead of a 422 banner. Screenshots go to $FARDP_SHOTS when set (checked by eye)."""
from __future__ import annotations

import os
from pathlib import Path

import pytest
from sqlalchemy import update

from lab_dash import trial_payload

from backend.jobs.models import Job, JobStage

pytestmark = pytest.mark.browser
SHOTS = os.environ.get("FARDP_SHOTS")


def shot(page, name: str) -> None:
    if SHOTS:
        Path(SHOTS).mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(Path(SHOTS) / f"{name}.png"), full_page=True)


def _finished(dash, job_id: int, workdir: Path) -> None:
    """Mark a queued job finished as a worker would (nothing trains here: the test lab's NullDispatcher)."""
    workdir.mkdir(parents=True, exist_ok=True)
    with dash.lab.app.state.session_factory() as s:
        s.execute(update(Job).where(Job.id == job_id).values(status="succeeded", progress=1.0, workdir=str(workdir)))
        s.execute(update(JobStage).where(JobStage.job_id == job_id).values(status="succeeded", progress=1.0))
        s.commit()


def _eval_only(dash, tmp_path, **body) -> tuple[int, int]:
    """A source job that trained (with loss curves) and an eval-only job reusing its stages."""
    src = dash.lab.post("/jobs", {"task": "dual_button_press", "stages": ["demos", "stage1", "stage2", "stage3"],
                                  **body}).json()["id"]
    _finished(dash, src, tmp_path / f"run-{src}")
    with dash.lab.app.state.session_factory() as s:
        s.execute(update(Job).where(Job.id == src).values(
            metrics_history=[{"stage": "stage1", "step": i, "loss": 1 / (1 + i)} for i in range(5)]))
        s.commit()
    r = dash.lab.post("/jobs", {"task": "dual_button_press", "stages": ["eval"], "from_job": src,
                                "overrides": ["runtime.tau=8"]})
    assert r.status_code == 201, r.text
    return src, r.json()["id"]


def test_results_name_the_aborted_trials_and_the_judged_view_counts_real_trials(dash, page):
    # four real trials the robot runtime reported aborted (the operator stopped them); one annotated a success since
    ids = [dash.upload(trial_payload(source="real", outcome="aborted", lane=None, seed=s, abort_reason="operator stop"))
           for s in range(4)]
    r = dash.lab.post(f"/trials/{ids[0]}/annotations", {"outcome": "success", "lane": "left"})
    assert r.status_code == 201, r.text
    dash.sign_in(page, "viewer")
    page.goto(f"{dash.url}/results?source=real")
    cell = page.wait_for_selector('#table-I tr[data-method="fardp"] td[data-n]')
    assert cell.query_selector(".kn").text_content() == "1/1"
    assert cell.query_selector(".aborted").text_content() == "3 aborted, not counted"
    assert "4 real trials, 3 of them aborted, not counted" in page.text_content("#source-banner")
    shot(page, "results-real-annotated")

    page.check('input[name="verdict"][value="judged"]')
    page.wait_for_function("() => document.querySelector('#table-I td[data-n] .aborted')?.textContent"
                           " === '4 aborted, not counted'")
    assert "No real trials yet" not in page.text_content("#tables")
    assert page.text_content("#table-I td[data-n] .kn") == "0/0"
    assert "4 real trials, 4 of them aborted" in page.text_content("#source-banner")
    assert "4 aborted, not counted" in page.text_content("#group-table")
    shot(page, "results-real-judged")
    assert page.js_errors == []


def test_job_page_and_grid_cell_show_success_with_the_wilson_interval(dash, page):
    exp = dash.lab.post("/experiments", {"name": "one cell", "grid": {
        "methods": ["fardp"], "tasks": ["dual_button_press"], "trials": 3, "seed_block": "development",
        "override_sets": [["stage1.optim.steps=10", "stage2.tau=1.0", "stage3.optim.steps=10",
                           "demos.episodes=4", "model.diffusion.num_train_steps=100"]]}}).json()["id"]
    assert dash.lab.post(f"/experiments/{exp}/launch").status_code == 200
    job_id = dash.lab.get(f"/experiments/{exp}/grid").json()["cells"][0]["job_id"]
    for seed, outcome in enumerate(["success", "success", "failure", "aborted"]):
        dash.upload(trial_payload(outcome=outcome, seed=seed, job_id=job_id, experiment_id=exp,
                                  lane=None if outcome == "aborted" else "left"))
    dash.sign_in(page, "viewer")
    page.goto(f"{dash.url}/jobs/{job_id}")
    page.wait_for_selector("#job-root[data-ready=true]")
    badge = page.wait_for_selector("#job-facts .success")
    assert badge.text_content() == "2/3 · 66.7% [21–94%] · 1 aborted, not counted"  # Wilson 95% of 2/3
    # the overrides wrap in their own column: their box does not run under the next label (seed)
    boxes = page.evaluate("""() => { const dts = [...document.querySelectorAll('#job-facts dt')];
        const i = dts.findIndex(d => d.textContent === 'overrides');
        const r = (e) => e.getBoundingClientRect();
        return [r(dts[i].nextElementSibling), r(dts[i + 1])].map(b => [b.left, b.right, b.top, b.bottom]); }""")
    (l1, r1, t1, b1), (l2, r2, t2, b2) = boxes
    assert r1 <= l2 or b1 <= t2 or r2 <= l1 or b2 <= t1, boxes  # no overlap
    shot(page, "job-page")

    page.goto(f"{dash.url}/experiments/{exp}")
    page.wait_for_selector("#experiment-root[data-ready=true]")
    result = page.wait_for_selector("#grid-table td.grid-cell .success")
    assert result.text_content() == "2/3 · 66.7% [21–94%] · 1 aborted, not counted"
    shot(page, "grid")
    assert page.js_errors == []


def test_jobs_list_marks_reused_stages_and_compare_shows_method_task_and_the_tau_that_ran(dash, page, tmp_path):
    src, ev = _eval_only(dash, tmp_path)
    reg = dash.lab.post("/jobs", {"task": "dual_button_press", "method": "regression", "stages": ["demos"]}).json()["id"]
    for seed in range(3):  # the eval-only job's trials ran at τ = 8 (runtime.tau), as each trial records it
        dash.upload(trial_payload(seed=seed, job_id=ev, info={"tau": 8.0}, config={"stage2": {"tau": 3.5}}))
        dash.upload(trial_payload(method="regression", seed=seed, job_id=reg, config={}))
    dash.sign_in(page, "viewer")
    page.goto(f"{dash.url}/jobs")
    page.wait_for_selector("body[data-ready=true]")
    row = page.wait_for_selector(f'#job-table tr[data-job-id="{ev}"] td.stages')
    assert row.query_selector(".runs").text_content() == "eval"
    assert row.query_selector(".reused").text_content() == f"(reused from job {src}: demos, stage1, stage2, stage3)"
    assert page.text_content(f'#job-table tr[data-job-id="{src}"] td.stages') == "demos → stage1 → stage2 → stage3"
    shot(page, "jobs-list")
    page.goto(f"{dash.url}/jobs/{ev}")  # its own page says why it has no loss curves, and links the source
    note = page.wait_for_selector("#loss-plot .no-loss")
    assert "stage1" in note.text_content() and note.query_selector("a").get_attribute("href") == f"/jobs/{src}"

    page.goto(f"{dash.url}/compare?jobs={ev},{reg}")
    page.wait_for_selector("#compare-root[data-ready=true]", timeout=20_000)
    cells = lambda key: [c.text_content() for c in page.query_selector_all(f'#config-diff tr[data-key="{key}"] td')]  # noqa: E731
    assert cells("method") == ["method", "fardp", "regression"]
    assert cells("τ that ran (trials)") == ["τ that ran (trials)", "8", "–"]
    assert "0 differ" not in page.text_content("#config-same")
    note = page.text_content("#loss-notes")
    assert f"job {ev}" in note and "reused demos, stage1, stage2, stage3 from job " + str(src) in note
    assert page.get_attribute("#loss-notes a", "href") == f"/jobs/{src}"
    shot(page, "compare-jobs")

    other = dash.lab.post("/jobs", {"task": "dual_switch_toggle", "stages": ["demos"]}).json()["id"]
    page.goto(f"{dash.url}/compare?jobs={src},{other}")
    page.wait_for_selector("#compare-root[data-ready=true]", timeout=20_000)
    assert cells("task") == ["task", "dual_button_press", "dual_switch_toggle"]
    assert page.evaluate("() => document.getElementById('loss-compare').layout.legend.yanchor") == "bottom"
    assert page.js_errors == []


def test_compare_of_one_experiment_explains_instead_of_a_422(dash, page):
    exp = dash.lab.post("/experiments", {"name": "alone"}).json()["id"]
    dash.sign_in(page, "viewer")
    page.goto(f"{dash.url}/compare?experiments={exp}")
    page.wait_for_selector("#compare-root[data-ready=true]")
    assert page.is_hidden("#page-error") and page.is_hidden("#compare-body")
    assert "needs two or more sides; this names one" in page.text_content("#compare-need-two")
    shot(page, "compare-one")
    assert page.js_errors == []


def test_favicon_is_served(dash):
    import httpx

    r = httpx.get(f"{dash.url}/favicon.ico")
    assert r.status_code == 200 and r.headers["content-type"] == "image/x-icon" and r.content[:4] == b"\0\0\1\0"


def test_every_bad_override_set_is_listed_with_its_line(dash, page):
    dash.sign_in(page, "annotator")
    page.goto(f"{dash.url}/experiments")
    page.wait_for_selector("body[data-ready=true]")
    page.fill('input[name="name"]', "typos")
    page.check('input[name="tasks"][value="dual_button_press"]')
    # line 1 is fine, line 2 is blank (skipped), lines 3 and 5 are bad, line 4 is the preset as it is
    page.fill('textarea[name="override_sets"]', "stage2.tau=1.0\n\ndemos.episodez=3\n-\nstage1.optim.lr=-1; eval.trials=x")
    page.click("#experiment-form button[type=submit]")
    page.wait_for_selector('[data-error-for="grid"] li')
    items = page.eval_on_selector_all('[data-error-for="grid"] li', "lis => lis.map(l => [l.dataset.line, l.textContent])")
    assert [line for line, _ in items] == ["3", "5", "5"], items
    assert items[0][1].startswith("line 3: ") and "demos.episodez" in items[0][1]
    assert {t.split(": ", 1)[0] for _, t in items[1:]} == {"line 5"}
    assert any("stage1.optim.lr" in t for _, t in items[1:]) and any("eval.trials" in t for _, t in items[1:])
    assert page.get_attribute('textarea[name="override_sets"]', "aria-invalid") == "true"
    assert dash.lab.get("/experiments").json()["total"] == 0
    shot(page, "grid-override-lines")
    assert page.js_errors == []
