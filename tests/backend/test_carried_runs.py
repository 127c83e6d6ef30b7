"""An unfinished training carried as files (``backend.campaigns.carried``) is checked before the lab keeps it: a
file whose sha256 differs from its manifest, a run trained under another config or training seed than the
campaign's spec gives that training, or one from another campaign is refused, named, and nothing is kept. (That a
kept run goes on from its step and ends as an uninterrupted one would: tests/backend/test_lab_campaign_run.py.)"""
from __future__ import annotations

import contextlib
import hashlib
import io
import json
import sqlite3
from pathlib import Path

import pytest

from backend.cli import main
from test_lab_campaign_run import SPEC

NODE = "train/fardp/dual_button_press/1"


@pytest.fixture(autouse=True)
def _own_settings(monkeypatch):
    for k in ("FARDP_DATA_DIR", "FARDP_DATABASE_URL", "FARDP_ARTIFACT_ROOT", "FARDP_BROKER_URL"):
        monkeypatch.delenv(k, raising=False)
    yield
    from backend.settings import get_settings

    get_settings.cache_clear()


def _training_config(spec_text: str, seed: int = 1) -> dict:
    from backend.campaigns.service import parse, training_overrides
    from fardp.config import to_dict
    from fardp.experiment import load_experiment

    spec = parse(spec_text)
    return to_dict(load_experiment(spec.preset, training_overrides(spec, "fardp", "dual_button_press", seed)))


def _carried(root: Path, config: dict, **manifest) -> Path:
    run = root / "unfinished" / "dual_button_press" / "fardp" / "train_seed_1"
    (run / "stage1").mkdir(parents=True)
    (run / "stage1" / "stage1.pt").write_bytes(b"a checkpoint's bytes")
    m = {"format": "fardp-unfinished-1", "campaign": "tiny", "node": NODE, "kind": "train", "row": "fardp",
         "task": "dual_button_press", "train_seed": 1, "config": config, "demos_sha256": None, "stage": "stage1",
         "step": 40, "stages_done": ["demos"], "source": {"run": "job 7 of the campaign tiny"},
         "files": {"stage1/stage1.pt": hashlib.sha256(b"a checkpoint's bytes").hexdigest()}, **manifest}
    (run / "carried.json").write_text(json.dumps(m))
    return run


def _import(tmp: Path, folder: Path, spec: Path) -> tuple[int, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(["import-results", str(folder), "--spec", str(spec), "--data-dir", str(tmp / "lab"), "--create"])
    return rc, out.getvalue() + err.getvalue()


def _kept(tmp: Path) -> list[tuple]:
    with sqlite3.connect(tmp / "lab" / "lab.sqlite") as c:
        return c.execute("select key, job_id from carried_runs").fetchall()


@pytest.fixture
def spec(tmp_path) -> Path:
    path = tmp_path / "tiny.yaml"
    path.write_text(SPEC)
    return path


def test_a_carried_run_of_the_campaigns_training_is_kept_for_its_job(tmp_path, spec):
    _carried(tmp_path / "carried", _training_config(SPEC))
    rc, out = _import(tmp_path, tmp_path / "carried", spec)
    assert rc == 0, out
    assert f"{NODE} (unfinished, stage1 step 40): goes on from stage1 step 40 when its job is made" in out
    assert _kept(tmp_path) == [(NODE, None)]


def test_a_run_carried_through_several_labs_names_each_lab_it_was_trained_in(tmp_path, spec):
    """A run carried twice (lab A to lab B, then B to here) keeps A's part of its history: what the next export and
    the cells record is every lab the training ran in, oldest first."""
    from types import SimpleNamespace

    from sqlalchemy import create_engine, update
    from sqlalchemy.orm import Session

    from backend.campaigns.carried import history
    from backend.campaigns.models import CarriedRun

    lab_a = {"stage": "stage1", "step": 12, "export_commit": "a" * 40, "run": "job 3 of the campaign tiny"}
    _carried(tmp_path / "carried", _training_config(SPEC), carried_from=[lab_a],
             source={"run": "job 7 of the campaign tiny", "export_commit": "b" * 40})
    rc, out = _import(tmp_path, tmp_path / "carried", spec)
    assert rc == 0, out
    with Session(create_engine(f"sqlite:///{tmp_path / 'lab' / 'lab.sqlite'}")) as session:
        assert history(session, SimpleNamespace(id=99)) == []  # a job that started from step 0
        session.execute(update(CarriedRun).values(job_id=99))  # what attach does when the job is made
        assert history(session, SimpleNamespace(id=99)) == [
            lab_a, {"stage": "stage1", "step": 40, "export_commit": "b" * 40, "run": "job 7 of the campaign tiny"}]


@pytest.mark.parametrize("tamper, says", [
    ("bytes", "stage1/stage1.pt is not the file carried.json lists (sha256 differs)"),
    ("steps", "trained under another config than the campaign 'tiny' gives " + NODE),
    ("seed", "trained under another config than the campaign 'tiny' gives " + NODE),
    ("campaign", "carried from the campaign 'other', not 'tiny'"),
    ("format", "not a carried run"),
])
def test_a_carried_run_that_is_not_the_campaigns_training_is_refused_and_nothing_is_kept(tmp_path, spec, tamper, says):
    config = _training_config(SPEC, seed=2 if tamper == "seed" else 1)
    if tamper == "steps":
        config["stage1"]["optim"]["steps"] += 1  # a longer training's checkpoint would not end as the spec's
    extra = {"campaign": "other"} if tamper == "campaign" else {"format": "v0"} if tamper == "format" else {}
    run = _carried(tmp_path / "carried", config, **extra)
    if tamper == "bytes":
        (run / "stage1" / "stage1.pt").write_bytes(b"another checkpoint")
    rc, out = _import(tmp_path, tmp_path / "carried", spec)
    assert rc == 2 and says in out, out
    assert _kept(tmp_path) == []
