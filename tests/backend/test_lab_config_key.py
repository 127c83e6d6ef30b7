"""Issue 22: every job and trial has a config key, results group by it (and by method, task, experiment,
source, τ), and a cell that pools several config keys says so."""
from __future__ import annotations

import pytest
from sqlalchemy import create_engine, text

from backend.migrate import upgrade
from backend.config_key import config_key
from lab_helpers import Lab, trial

CONFIG_A = {"stage2": {"tau": 3.5, "optim": {"threads": 1}}, "stage1": {"steps": 60}}
CONFIG_B = {"stage2": {"tau": 1.0, "optim": {"threads": 1}}, "stage1": {"steps": 60}}


@pytest.fixture
def lab(sqlite_url, tmp_path):
    return Lab(sqlite_url, tmp_path)


def _upload(lab, n, k, config, method="fardp", task="dual_button_press", **kw):
    body = [trial(method=method, task=task, outcome="success" if i < k else "failure", channels=1, n=5,
                  config=config, **kw) for i in range(n)]
    r = lab.post("/trials/bulk", {"trials": body})
    assert r.status_code == 201, r.text
    return r.json()["ids"]


def test_trials_get_the_key_of_their_config_and_tau(lab):
    ids = _upload(lab, 1, 1, CONFIG_A) + _upload(lab, 1, 1, {**CONFIG_A, "stage2": {**CONFIG_A["stage2"],
                                                                                   "optim": {"threads": 8}}})
    a, b = (lab.get(f"/trials/{i}").json() for i in ids)
    assert a["config_key"] == config_key(CONFIG_A) and len(a["config_key"]) == 12
    assert b["config_key"] == a["config_key"]  # threads do not change behaviour
    assert a["tau"] == 3.5
    none = lab.get(f"/trials/{_upload(lab, 1, 1, {})[0]}").json()
    assert none["config_key"] is None and none["tau"] is None


def test_a_job_has_the_key_of_its_resolved_config_and_its_trials_inherit_it(lab):
    job = lab.post("/jobs", {"task": "dual_button_press", "stages": ["demos"], "overrides": ["stage1.threads=2"]})
    assert job.status_code == 201, job.text
    other = lab.post("/jobs", {"task": "dual_button_press", "stages": ["demos"], "overrides": ["stage2.tau=1.0"]})
    j, o = job.json(), other.json()
    assert j["config_key"] and j["config_key"] != o["config_key"]
    detail = lab.get(f"/jobs/{j['id']}").json()
    assert j["config_key"] == config_key(detail["config"])
    plain = lab.post("/jobs", {"task": "dual_button_press", "stages": ["demos"]}).json()
    assert plain["config_key"] == j["config_key"]  # stage1.threads=2 changed nothing that matters
    tid = _upload(lab, 1, 1, {}, job_id=o["id"])[0]  # a trial without a config takes its job's key
    assert lab.get(f"/trials/{tid}").json()["config_key"] == o["config_key"]


def test_grouping_by_config_key_splits_a_mixed_cell(lab):
    _upload(lab, 4, 3, CONFIG_A)
    _upload(lab, 4, 0, CONFIG_B)
    _upload(lab, 2, 2, CONFIG_A, method="dp")
    pooled = lab.get("/results/groups?group_by=method,task&source=sim").json()
    assert pooled["group_by"] == ["method", "task"]
    fardp = next(r for r in pooled["rows"] if r["group"]["method"] == "fardp")
    assert (fardp["k"], fardp["n"], fardp["mixed_configs"]) == (3, 8, True)
    assert fardp["config_keys"] == {config_key(CONFIG_A): 4, config_key(CONFIG_B): 4}
    dp = next(r for r in pooled["rows"] if r["group"]["method"] == "dp")
    assert dp["mixed_configs"] is False
    split = lab.get("/results/groups?group_by=method,task,config_key&source=sim").json()
    cells = {(r["group"]["method"], r["group"]["config_key"]): (r["k"], r["n"], r["mixed_configs"])
             for r in split["rows"]}
    assert cells == {("fardp", config_key(CONFIG_A)): (3, 4, False), ("fardp", config_key(CONFIG_B)): (0, 4, False),
                     ("dp", config_key(CONFIG_A)): (2, 2, False)}
    by_tau = lab.get("/results/groups?group_by=tau&method=fardp").json()
    assert by_tau["group_by"] == ["tau", "source"]  # no source chosen: never pooled across sources
    assert [(r["group"], r["k"], r["n"]) for r in by_tau["rows"]] == [({"tau": 1.0, "source": "sim"}, 0, 4),
                                                                    ({"tau": 3.5, "source": "sim"}, 3, 4)]
    # the paper tables flag the same cell
    tables = lab.get("/results/tables").json()
    row = next(r for r in tables["tables"][0]["rows"] if r["method"] == "fardp")
    assert row["cells"]["dual_button_press"]["mixed_configs"] is True
    r = lab.get("/results/groups?group_by=method,colour")
    assert r.status_code == 422 and r.json()["field"] == "group_by" and "'colour'" in r.json()["detail"]
    csv_text = lab.get("/results/groups/export?group_by=method,config_key&source=sim&format=csv").text
    assert csv_text.splitlines()[0].startswith("method,config_key,")


def test_the_migration_backfills_stored_configs(tmp_path):
    url = f"sqlite:///{tmp_path / 'old.sqlite'}"
    upgrade(url, "0003")
    engine = create_engine(url)
    import json

    with engine.begin() as c:
        c.execute(text("INSERT INTO jobs (id, task, method, preset, overrides, seed, config, status, "
                       "cancel_requested, attempt, progress, message, metrics, metrics_history, log_tail, created_at,"
                       " updated_at) VALUES (1, 'dual_button_press', 'fardp', 'tiny', '[]', 0, :cfg, 'succeeded', 0,"
                       " 1, 1.0, '', '{}', '[]', '', '2026-12-01', '2026-12-01')"), {"cfg": json.dumps(CONFIG_B)})
        for uid, job, cfg, info in (("trialwithcfg1", None, CONFIG_A, {}), ("trialofjob001", 1, {}, {"tau": 1.05}),
                                    ("trialnocfg001", None, {}, {})):
            c.execute(text("INSERT INTO trials (uid, job_id, task, method, source, outcome, duration_s, info, config,"
                           " eff_outcome, annotation_count, created_at) VALUES (:uid, :job, 'dual_button_press', "
                           "'fardp', 'sim', 'success', 1.0, :info, :cfg, 'success', 0, '2026-12-01')"),
                      {"uid": uid, "job": job, "cfg": json.dumps(cfg), "info": json.dumps(info)})
    upgrade(url)
    with engine.connect() as c:
        got = {r[0]: (r[1], r[2]) for r in c.execute(text("SELECT uid, config_key, tau FROM trials"))}
        job_key = c.execute(text("SELECT config_key FROM jobs")).scalar()
    engine.dispose()
    assert job_key == config_key(CONFIG_B)
    assert got == {"trialwithcfg1": (config_key(CONFIG_A), 3.5), "trialofjob001": (config_key(CONFIG_B), 1.05),
                   "trialnocfg001": (None, None)}
