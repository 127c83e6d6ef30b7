"""The API additions the dashboard reads (no browser): the paper's tables per source, the trial
list's lane filter and sort, the config keys of a preset."""
from __future__ import annotations

import pytest

from lab_dash import register_paper_methods, unregister
from lab_helpers import Lab, trial


@pytest.fixture
def lab(sqlite_url, tmp_path):
    added = register_paper_methods()
    yield Lab(sqlite_url, tmp_path)
    unregister(added)


def _upload(lab, method, task, k, n, source="sim", lane="left"):
    body = [trial(method=method, task=task, outcome="success" if i < k else "failure", source=source, lane=lane,
                  channels=1, n=5) for i in range(n)]
    assert lab.post("/trials/bulk", {"trials": body}).status_code == 201


def test_tables_follow_the_paper_layout_and_never_pool_sources(lab):
    _upload(lab, "fardp", "dual_box_flip", 14, 20)
    _upload(lab, "fardp", "dual_button_press", 18, 20)
    _upload(lab, "dp", "dual_button_press", 2, 20, lane="right")
    _upload(lab, "hf_distilled", "dual_button_press", 14, 20)
    _upload(lab, "fardp", "dual_button_press", 0, 5, source="real")
    sim = lab.get("/results/tables").json()
    assert sim["source"] == "sim" and [t["label"] for t in sim["tasks"]] == ["Box", "Switch", "Button"]
    tables = {t["id"]: t for t in sim["tables"]}
    assert set(tables) == {"I", "II"}  # Table III needs two of its methods
    assert [r["method"] for r in tables["I"]["rows"]] == ["dp", "fardp"]  # baselines first, ours last
    assert [r["method"] for r in tables["II"]["rows"]] == ["hf_distilled", "fardp"]
    fardp = tables["I"]["rows"][1]
    assert fardp["cells"]["dual_button_press"]["k"] == 18 and fardp["cells"]["dual_switch_toggle"]["n"] == 0
    assert fardp["average"] == pytest.approx((14 / 20 + 18 / 20) / 2)  # mean of the task rates with trials
    assert fardp["pooled"]["k"] == 32 and fardp["pooled"]["n"] == 40
    lo, hi = fardp["cells"]["dual_button_press"]["ci"]
    assert 0.68 < lo < 0.7 and 0.97 < hi < 0.98  # Wilson 95% for 18/20
    lanes = {(r["method"], r["task"]): r["lanes"] for r in sim["lanes"]}
    assert lanes[("dp", "dual_button_press")] == {"right": 20}
    real = lab.get("/results/tables?source=real").json()
    assert [(r["method"], r["cells"]["dual_button_press"]["n"]) for r in real["tables"][0]["rows"]] == [("fardp", 5)]
    assert lab.get("/results/tables?source=both").status_code == 422


def test_trial_list_lane_filter_and_sort(lab):
    for lane, duration in (("left", 3.0), ("right", 1.0), (None, 2.0)):
        assert lab.post("/trials", trial(lane=lane, duration_s=duration, channels=1, n=5)).status_code == 201
    assert [t["eff_lane"] for t in lab.get("/trials?lane=none").json()["items"]] == [None]
    assert [t["duration_s"] for t in lab.get("/trials?sort=duration_s").json()["items"]] == [1.0, 2.0, 3.0]
    assert [t["duration_s"] for t in lab.get("/trials?sort=-duration_s").json()["items"]] == [3.0, 2.0, 1.0]
    r = lab.get("/trials?sort=colour")
    assert r.status_code == 422 and r.json()["field"] == "sort"


def test_config_keys_of_a_preset(lab):
    keys = lab.get("/meta/config?preset=tiny").json()["keys"]
    assert keys["demos.episodes"] == 4 and "stage3.optim.steps" in keys
    r = lab.get("/meta/config?preset=huge")
    assert r.status_code == 422 and r.json()["field"] == "preset"
