"""Results "as judged" (the simulator's or the robot's own verdict) against "as annotated" (the newest
annotation counts, the default): an annotation that overrides a verdict moves only the annotated count."""
from __future__ import annotations

import pytest

from lab_helpers import Lab, trial


@pytest.fixture
def lab(db_url, tmp_path):
    return Lab(db_url, tmp_path)


def _rate(lab, **params):
    query = "&".join(f"{k}={v}" for k, v in params.items())
    (rate,) = lab.get(f"/results/summary?{query}").json()["rates"]
    return rate["k"], rate["n"], rate["lanes"]


def _cell(lab, **params):
    query = "&".join(f"{k}={v}" for k, v in params.items())
    body = lab.get(f"/results/tables?{query}").json()
    (row,) = [r for t in body["tables"] for r in t["rows"] if r["method"] == "fardp"][:1]
    c = row["cells"]["dual_button_press"]
    return body["verdict"], c["k"], c["n"]


def test_judged_reads_the_runs_verdict_and_annotated_the_newest_annotation(lab):
    ids = [lab.post("/trials", trial(source="sim", outcome="success", lane="left")).json()["trial"]["id"]
           for _ in range(3)]
    real = [lab.post("/trials", trial(source="real", outcome="failure")).json()["trial"]["id"] for _ in range(2)]
    # a person overrides the simulator on one sim trial, and judges one real trial a success
    r = lab.post(f"/trials/{ids[0]}/annotations", {"outcome": "failure", "failure_category": "timeout",
                                                    "lane": "right", "confirm_override": True})
    assert r.status_code == 201, r.text
    assert lab.post(f"/trials/{real[0]}/annotations", {"outcome": "success", "lane": "middle_left"}).status_code == 201

    assert _rate(lab, source="sim") == _rate(lab, source="sim", verdict="annotated") == (2, 3, {"left": 2, "right": 1})
    assert _rate(lab, source="sim", verdict="judged") == (3, 3, {"left": 3})
    assert _rate(lab, source="real")[:2] == (1, 2) and _rate(lab, source="real", verdict="judged")[:2] == (0, 2)
    # annotated_only still picks the trials people annotated; judged then shows what the run had said of them
    assert _rate(lab, source="sim", annotated_only="true", verdict="judged")[:2] == (1, 1)
    assert _rate(lab, source="sim", annotated_only="true")[:2] == (0, 1)

    assert _cell(lab, source="sim") == ("annotated", 2, 3)
    assert _cell(lab, source="sim", verdict="judged") == ("judged", 3, 3)
    # the grouped view and the exports take the same choice
    (g,) = lab.get("/results/groups?group_by=method,task&source=sim&verdict=judged").json()["rows"]
    assert (g["k"], g["n"]) == (3, 3)
    (g,) = lab.get("/results/groups?group_by=method,task&source=sim").json()["rows"]
    assert (g["k"], g["n"]) == (2, 3)
    rows = lab.get("/results/tables/export?format=json&source=sim&verdict=judged").json()
    cell = [r for r in rows if r["method"] == "fardp" and r["task"] == "dual_button_press"][0]
    assert (cell["k"], cell["n"]) == (3, 3)
    r = lab.get("/results/tables?verdict=robot")
    assert r.status_code == 422 and "verdict" in r.json()["detail"]
