"""Issue 23, points 6-10: inputs the database cannot hold are a 422 naming the field, on SQLite and
PostgreSQL alike (each case here was a 500 on one backend or both), and the OpenAPI contract documents the
error answers as they are. A schema change (64-bit seeds) migrates existing data."""
from __future__ import annotations

import json

import numpy as np

import pytest
from sqlalchemy import text

from backend.db import make_engine
from backend.migrate import upgrade
from lab_helpers import Lab, b64, trial


@pytest.fixture
def lab(db_url, tmp_path):
    return Lab(db_url, tmp_path)


BIG = [2**31, 2**63, 2**64 + 5]


@pytest.mark.parametrize("value", BIG)
def test_ids_and_offsets_beyond_the_columns_are_422(lab, value):
    for path in (f"/trials/{value}", f"/jobs/{value}", f"/experiments/{value}", f"/checkpoints/{value}",
                 f"/trials/{value}/traces/x", f"/trials/{value}/annotations"):
        r = lab.get(path)
        assert r.status_code == 422, (path, r.text)
    for query in ({"offset": value}, {"job_id": value}, {"experiment_id": value}):
        r = lab.get("/trials", params=query)
        assert r.status_code == 422, (query, r.text)
        assert r.json()["field"].startswith("query.")
    assert lab.post(f"/jobs/{value}/cancel").status_code == 422
    assert lab.post("/trials", trial(experiment_id=value)).status_code == 422
    r = lab.post("/jobs", {"task": "dual_button_press", "stages": ["demos"], "seed": value})
    assert r.status_code == (201 if value < 2**63 else 422), r.text


def test_seeds_are_64_bit(lab):
    r = lab.post("/jobs", {"task": "dual_button_press", "stages": ["demos"], "seed": 2**40})
    assert r.status_code == 201 and lab.get(f"/jobs/{r.json()['id']}").json()["seed"] == 2**40
    tid = lab.post("/trials", trial(seed=-(2**62))).json()["trial"]["id"]
    assert lab.get(f"/trials/{tid}").json()["seed"] == -(2**62)
    assert lab.post("/trials", trial(seed=2**63)).status_code == 422
    assert lab.post("/jobs", {"task": "dual_button_press", "seed": -1}).status_code == 422


@pytest.mark.parametrize("since", ["2026-01-01T00:00:00", "0001-01-01T00:00:00+01:00", "9999-12-31T23:59:59-12:00",
                                   "not a date"])
def test_dates_without_a_zone_or_out_of_range_are_422(lab, since):
    for path in ("/trials", "/results/summary"):
        r = lab.get(path, params={"since": since})
        assert r.status_code == 422, (path, r.text)
        assert r.json()["field"] == "query.since"
        assert lab.get(path, params={"until": since}).status_code == 422
    assert lab.get("/trials", params={"since": "2026-01-01T00:00:00Z"}).status_code == 200
    assert lab.get("/results/summary", params={"until": "2026-01-01T00:00:00+05:30"}).status_code == 200


def test_nul_bytes_are_422_in_bodies_filters_and_paths(lab):
    cases = [
        lab.post("/experiments", {"name": "a\x00b"}),
        lab.post("/experiments", {"name": "ok", "description": "x\x00"}),
        lab.post("/trials", trial(abort_reason="cut\x00")),
        lab.post("/trials", trial(task="dual\x00")),
        lab.post("/jobs", {"task": "dual_button_press", "overrides": ["demos.episodes=2\x00"]}),
        lab.post("/users", {"name": "x\x00"}, role="admin"),
        lab.get("/trials", params={"task": "a\x00b"}),
        lab.get("/jobs", params={"method": "\x00"}),
        lab.get("/trials/by-uid/abcdefgh%00"),
        lab.get("/checkpoints", params={"sha256": "\x00"}),
    ]
    assert [r.status_code for r in cases] == [422] * len(cases), [r.text for r in cases]
    assert all("NUL" in r.json()["detail"] for r in cases)
    tid = lab.post("/trials", trial()).json()["trial"]["id"]
    assert lab.post(f"/trials/{tid}/annotations", {"outcome": "success", "note": "a\x00"}).status_code == 422


@pytest.mark.parametrize("change,field", [
    (lambda b: b["traces"][0].update(t0=float("nan")), "t0"),
    (lambda b: b["traces"][0].update(t0=float("inf")), "t0"),
    (lambda b: b["traces"][0].update(rate_hz=1e-310), "rate_hz"),
    (lambda b: b["traces"][0].update(rate_hz=float("inf")), "rate_hz"),
    (lambda b: b.update(info={"calib": [1.0, float("nan")]}), "info"),
    (lambda b: b.update(config={"stage2": {"tau": float("inf")}}), "config"),
    (lambda b: b.update(duration_s=float("nan")), "duration_s"),
])
def test_nan_and_inf_in_trial_metadata_are_422_naming_the_field(lab, change, field):
    body = trial()
    change(body)
    r = lab.post("/trials", body)  # lab.post sends NaN/Infinity literals, as a sloppy client would
    assert r.status_code == 422, r.text
    assert field in r.json()["field"] and field in r.json()["detail"]
    assert lab.get("/trials").json()["total"] == 0


def test_the_openapi_contract_documents_errors_and_enums(lab):
    spec = lab.client.get("/api/v1/openapi.json").json()
    error = {"$ref": "#/components/schemas/ErrorOut"}
    for path, ops in spec["paths"].items():
        if path.endswith("/health"):
            continue
        for method, op in ops.items():
            for code in ("400", "401", "403", "404", "409", "422"):
                assert op["responses"][code]["content"]["application/json"]["schema"] == error, (path, method, code)
            if method == "post":
                assert "413" in op["responses"]
    assert "HTTPValidationError" not in spec["components"]["schemas"]
    job = spec["components"]["schemas"]["JobCreate"]["properties"]
    assert "dual_button_press" in job["task"]["enum"] and "fardp" in job["method"]["enum"]
    # and the 422 body that the API sends has that documented shape
    body = lab.post("/trials", {"uid": "x"}).json()
    assert isinstance(body["detail"], str) and isinstance(body["errors"], list) and "field" in body


def test_existing_data_migrates(tmp_path, db_url):
    """A database at revision 0001 with a job whose metrics hold a NaN (what a diverged stage left on
    SQLite) and a trial with traces: after the upgrade every row is still there, the NaN reads as null,
    and 64-bit seeds fit."""
    if db_url.startswith("sqlite"):
        url = f"sqlite:///{tmp_path / 'old.sqlite'}"
    else:
        pytest.skip("the 0001 fixture is a SQLite file; PostgreSQL gets the same revisions from the fixture")
    upgrade(url, "0001")
    eng = make_engine(url)
    with eng.begin() as c:
        c.execute(text("INSERT INTO jobs (id, task, method, preset, overrides, seed, config, status, cancel_requested, "
                       "attempt, progress, message, metrics, metrics_history, log_tail, created_at, updated_at) VALUES "
                       "(1, 'dual_button_press', 'fardp', 'tiny', '[]', 7, '{}', 'succeeded', 0, 1, 1.0, '', "
                       "'{\"loss\": NaN}', '[{\"stage\": \"stage1\", \"loss\": Infinity}]', '', "
                       "'2026-12-01 00:00:00+00:00', '2026-12-01 00:00:00+00:00')"))
        # a trial with two channels, written as revision 0001 stored it (today's models have later columns)
        c.execute(text("INSERT INTO trials (id, uid, task, method, source, outcome, duration_s, info, config, "
                       "eff_outcome, annotation_count, created_at) VALUES (1, 'oldtrial0001', 'dual_button_press', "
                       "'fardp', 'sim', 'success', 1.0, '{}', '{}', 'success', 0, '2026-12-01 00:00:00+00:00')"))
        for channel in ("force_z", "sigma"):
            c.execute(text("INSERT INTO traces (trial_id, channel, n, dtype, \"values\", t0, rate_hz, vmin, vmax) "
                           "VALUES (1, :ch, 3, '<f8', :v, 0.0, 30.0, 0.0, 2.0)"),
                      {"ch": channel, "v": np.arange(3.0).astype("<f8").tobytes()})
    eng.dispose()
    tid = 1
    upgrade(url)
    lab = Lab(url, tmp_path / "lab")
    job = lab.get("/jobs/1")
    assert job.status_code == 200, job.text
    assert job.json()["metrics"] == {"loss": None} and job.json()["seed"] == 7
    assert json.loads(lab.get("/jobs/1").text)["metrics_history"][0]["loss"] is None
    assert len(lab.get(f"/trials/{tid}").json()["channels"]) == 2
    assert lab.post("/trials", trial(seed=2**62)).status_code == 201
