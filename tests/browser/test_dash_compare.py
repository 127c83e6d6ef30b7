"""The compare view of two jobs (/compare?jobs=a,b, a shareable URL): the diff of their resolved configs, their
loss curves with a panel (and x axis) per stage, the success table with Fisher's p-value and McNemar's on the
seeds both ran, lane coverage, and one shared seed's sigma / mode / wrench overlaid. Jobs are queued through
the API (nothing trains: the test lab's NullDispatcher); their metrics and trials are stored as a worker would."""
from __future__ import annotations

import pytest
from sqlalchemy import update

from lab_dash import trial_payload

from backend.jobs.models import Job
from fardp.eval.stats import fisher_exact, mcnemar_paired

pytestmark = pytest.mark.browser


def _history(scale: float) -> list[dict]:
    return ([{"stage": "stage1", "step": s, "loss": scale / (1 + s)} for s in range(0, 100, 10)]
            + [{"stage": "stage2", "step": s, "loss": -0.1 * s} for s in range(0, 30, 10)])


def seed_two_jobs(dash) -> tuple[int, int]:
    """Job a (tau 3.5): 8/10 on seeds 0..9; job b (tau 1.0): 3/10 on the same seeds."""
    a = dash.lab.post("/jobs", {"task": "dual_button_press", "stages": ["demos"]}).json()["id"]
    b = dash.lab.post("/jobs", {"task": "dual_button_press", "stages": ["demos"],
                                "overrides": ["stage2.tau=1.0"]}).json()["id"]
    with dash.lab.app.state.session_factory() as s:
        for job_id, scale in ((a, 1.0), (b, 2.0)):
            s.execute(update(Job).where(Job.id == job_id).values(metrics_history=_history(scale)))
        s.commit()
    for seed in range(10):
        for job_id, wins in ((a, 8), (b, 3)):
            ok = seed < wins
            dash.upload(trial_payload(seed=seed, job_id=job_id, outcome="success" if ok else "failure",
                                      lane="left" if job_id == a or seed % 2 else "right"))
    return a, b


def test_compare_two_jobs_diff_losses_and_p_value(dash, page):
    a, b = seed_two_jobs(dash)
    dash.sign_in(page, "viewer")
    page.goto(f"{dash.url}/compare?jobs={a},{b}")
    page.wait_for_selector("#compare-root[data-ready=true]", timeout=20_000)

    # the config diff names the key that differs, with each job's value
    row = page.wait_for_selector('#config-diff tr[data-key="stage2.tau"]')
    assert [c.text_content() for c in row.query_selector_all("td")] == ["stage2.tau", "3.5", "1"]
    keys = page.eval_on_selector_all("#config-diff tbody tr", "rows => rows.map(r => r.dataset.key)")
    assert keys == ["stage2.tau"]

    # loss curves: each job's stage1 and stage2 curve, stage1 on the first x axis and stage2 on its own
    curves = page.evaluate("""() => document.getElementById('loss-compare').data.map(
        d => [d.name, d.xaxis || 'x', d.x.length])""")
    assert sorted(map(tuple, curves)) == sorted([
        (f"job {a} · fardp · dual_button_press · stage1 loss", "x", 10),
        (f"job {b} · fardp · dual_button_press · stage1 loss", "x", 10),
        (f"job {a} · fardp · dual_button_press · stage2 loss", "x2", 3),
        (f"job {b} · fardp · dual_button_press · stage2 loss", "x2", 3)])

    # success side by side, with the p-values of scipy's Fisher and McNemar's on the 10 shared seeds
    assert [c.text_content() for c in page.query_selector_all('#success-table tr[data-task] .kn')] == ["8/10", "3/10"]
    fisher = fisher_exact(8, 10, 3, 10)
    mcnemar = mcnemar_paired({s: s < 8 for s in range(10)}, {s: s < 3 for s in range(10)})
    assert float(page.text_content("#tests-table .fisher-p")) == pytest.approx(fisher, abs=6e-4)  # 3 decimals
    assert float(page.text_content("#tests-table .mcnemar-p")) == pytest.approx(mcnemar.pvalue, abs=6e-4)
    assert mcnemar.n == 10 and fisher < 0.1
    lanes = page.query_selector_all("#lane-table tbody tr")
    assert len(lanes) == 2 and "1 of 4" in lanes[0].text_content() and "2 of 4" in lanes[1].text_content()

    # one seed both ran: the sigma of both trials overlaid (the two jobs' trials of seed 0)
    page.wait_for_function("() => (document.getElementById('pair-plot').data || []).length > 0")
    names = page.evaluate("() => document.getElementById('pair-plot').data.map(d => d.name)")
    assert sum(n.endswith(" σ") for n in names) == 2 and sum(n.endswith(" mode") for n in names) == 2

    # the JSON twin is the API call the page made
    twin = page.get_attribute("#json-twin", "href")
    assert twin == f"/api/v1/compare?jobs={a}%2C{b}"
    data = dash.lab.get(f"/compare?jobs={a},{b}").json()
    assert data["tests"][0]["fisher_p"] == pytest.approx(fisher)
    assert page.js_errors == []


def test_compare_needs_two_sides_that_exist(dash):
    a, _ = seed_two_jobs(dash)
    r = dash.lab.get(f"/compare?jobs={a}")
    assert r.status_code == 422 and "two or more" in r.json()["detail"]
    r = dash.lab.get(f"/compare?jobs={a},999")
    assert r.status_code == 422 and r.json()["field"] == "jobs" and "999" in r.json()["detail"]
    assert dash.lab.get("/compare?jobs=1;2").status_code == 422


def test_download_the_compare_tables_as_csv_matching_the_api(dash, page):
    import csv
    from pathlib import Path

    a, b = seed_two_jobs(dash)
    dash.sign_in(page, "viewer")
    page.goto(f"{dash.url}/compare?jobs={a},{b}")
    page.wait_for_selector("#compare-root[data-ready=true]", timeout=20_000)
    api = dash.lab.get(f"/compare?jobs={a},{b}").json()

    def download(selector):
        with page.expect_download() as info:
            page.click(selector)
        with open(Path(info.value.path()), newline="") as f:
            return list(csv.DictReader(f))

    success = download("#export-success-csv")
    want = [(r["task"], i, c["k"], c["n"]) for r in api["success"] for i, c in enumerate(r["cells"])]
    assert [(r["task"], int(r["group"]), int(r["k"]), int(r["n"])) for r in success] == want
    assert sorted((int(r["k"]), int(r["n"])) for r in success) == [(3, 10), (8, 10)]
    (test,) = download("#export-tests-csv")
    assert float(test["fisher_p"]) == pytest.approx(api["tests"][0]["fisher_p"])
    assert int(test["mcnemar_n"]) == 10 and float(test["mcnemar_p_value"]) == pytest.approx(
        api["tests"][0]["mcnemar"]["p_value"])
    r = dash.lab.get(f"/compare/export?jobs={a},{b}&table=config&format=json")
    assert r.status_code == 200 and r.json() == [{"key": "stage2.tau", f"job {a}": 3.5, f"job {b}": 1.0}]
    assert dash.lab.get(f"/compare/export?jobs={a}&table=success").status_code == 422  # one side: nothing to compare
