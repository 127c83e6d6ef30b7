"""Issue 22: the download buttons of the trials and results pages give CSVs whose rows are the API's."""
from __future__ import annotations

import csv
from pathlib import Path

import pytest

from lab_helpers import trial

pytestmark = pytest.mark.browser


def _download(page, selector) -> list[dict]:
    with page.expect_download() as info:
        page.click(selector)
    with open(Path(info.value.path()), newline="") as f:
        return list(csv.DictReader(f))


def test_download_a_trial_csv_and_the_results_csv(dash, page):
    r = dash.lab.post("/trials/bulk", {"trials": [trial(method="fardp", outcome=o, lane="left", channels=1, n=10)
                                                  for o in ("success", "success", "failure")]
                                       + [trial(method="dp", outcome="failure", lane="right", channels=1, n=10)]})
    assert r.status_code == 201, r.text
    dash.sign_in(page, "viewer")
    page.goto(f"{dash.url}/trials?method=fardp")
    page.wait_for_function("() => document.querySelectorAll('#trial-table tbody tr').length === 3")
    rows = _download(page, "#export-csv")
    api = dash.lab.get("/trials?method=fardp").json()["items"]
    assert [(int(r["id"]), r["method"], r["eff_outcome"], r["eff_lane"]) for r in rows] == \
        [(t["id"], t["method"], t["eff_outcome"], t["eff_lane"]) for t in api]

    page.goto(f"{dash.url}/results")
    page.wait_for_selector("#table-I")
    rows = _download(page, "#export-csv")
    cells = {(r["method"], r["task"]): (int(r["k"]), int(r["n"])) for r in rows if r["table"] == "I"}
    tables = dash.lab.get("/results/tables").json()
    for row in tables["tables"][0]["rows"]:
        for task, c in row["cells"].items():
            assert cells[(row["method"], task)] == (c["k"], c["n"])
    assert cells[("fardp", "dual_button_press")] == (2, 3) and cells[("dp", "dual_button_press")] == (0, 1)
    assert page.js_errors == []
