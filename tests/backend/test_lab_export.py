"""Issue 22: CSV and JSON exports of the results tables and the trial list, through the API (documented in
the spec), with the same filters as the views they export."""
from __future__ import annotations

import csv
import io

import pytest

from lab_helpers import Lab, trial


@pytest.fixture
def lab(sqlite_url, tmp_path):
    return Lab(sqlite_url, tmp_path)


def _upload(lab, method, task, k, n, source="sim"):
    body = [trial(method=method, task=task, outcome="success" if i < k else "failure", source=source,
                  channels=1, n=5) for i in range(n)]
    assert lab.post("/trials/bulk", {"trials": body}).status_code == 201


def _csv(r) -> list[dict]:
    assert r.status_code == 200, r.text
    assert r.headers["content-type"].startswith("text/csv")
    assert r.headers["content-disposition"].startswith("attachment; filename=")
    return list(csv.DictReader(io.StringIO(r.text)))


def test_results_tables_export_matches_the_tables(lab):
    _upload(lab, "fardp", "dual_button_press", 7, 10)
    _upload(lab, "dp", "dual_button_press", 2, 10)
    _upload(lab, "fardp", "dual_box_flip", 1, 4)
    _upload(lab, "fardp", "dual_box_flip", 3, 3, source="real")
    rows = _csv(lab.get("/results/tables/export?format=csv"))
    cell = {(r["table"], r["method"], r["task"]): r for r in rows}
    fardp = cell[("I", "fardp", "dual_button_press")]
    assert (fardp["k"], fardp["n"], float(fardp["rate"])) == ("7", "10", 0.7)
    tables = lab.get("/results/tables").json()
    api = tables["tables"][0]["rows"][1]["cells"]["dual_button_press"]
    assert [float(fardp["ci_low"]), float(fardp["ci_high"])] == pytest.approx(api["ci"])
    assert cell[("I", "dp", "dual_button_press")]["k"] == "2"
    avg = cell[("I", "fardp", "avg")]
    assert (avg["k"], avg["n"]) == ("8", "14") and float(avg["rate"]) == pytest.approx((0.7 + 0.25) / 2)
    assert cell[("I", "dp", "dual_switch_toggle")]["n"] == "0" and cell[("I", "dp", "dual_switch_toggle")]["rate"] == ""
    assert {r["source"] for r in rows} == {"sim"}  # the real trials are another export
    real = lab.get("/results/tables/export?format=json&source=real")
    assert real.headers["content-type"] == "application/json"
    box = [r for r in real.json() if r["task"] == "dual_box_flip"]
    assert [(r["method"], r["k"], r["n"]) for r in box] == [("fardp", 3, 3)]


def test_trial_export_follows_the_list_filters_and_sort(lab):
    _upload(lab, "fardp", "dual_button_press", 2, 3)
    _upload(lab, "dp", "dual_button_press", 1, 2)
    listed = lab.get("/trials?method=fardp&sort=id").json()["items"]
    rows = _csv(lab.get("/trials/export?method=fardp&sort=id&format=csv"))
    assert [int(r["id"]) for r in rows] == [t["id"] for t in listed]
    assert [r["eff_outcome"] for r in rows] == [t["eff_outcome"] for t in listed]
    assert rows[0]["info"] == "{}" and rows[0]["failure_category"] == ""  # JSON for dicts, empty for null
    as_json = lab.get("/trials/export?method=fardp&sort=id&format=json").json()
    assert [t["uid"] for t in as_json] == [t["uid"] for t in listed]
    assert lab.get("/trials/export?format=xml").status_code == 422
    assert lab.client.get("/api/v1/trials/export").status_code == 401  # no credential, no export


def test_a_too_large_export_is_refused_with_a_hint(lab, monkeypatch):
    from backend import export

    monkeypatch.setattr(export, "MAX_EXPORT_ROWS", 2)
    _upload(lab, "fardp", "dual_button_press", 1, 3)
    r = lab.get("/trials/export")
    assert r.status_code == 422 and "narrow the filters" in r.json()["detail"]


def test_exports_are_documented_in_the_spec(lab):
    spec = lab.client.get("/api/v1/openapi.json").json()
    for path in ("/api/v1/trials/export", "/api/v1/results/tables/export"):
        content = spec["paths"][path]["get"]["responses"]["200"]["content"]
        assert set(content) == {"text/csv", "application/json"}
