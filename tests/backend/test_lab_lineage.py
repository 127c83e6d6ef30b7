"""Lineage: a trial leads to its job, the job's stages with the commit each ran on, their checkpoints (sha256,
parent) and the hash of the demos the job trained on. A real job runs in-process with stand-in stages (the
machinery is the worker's own; only the training is replaced)."""
from __future__ import annotations

import hashlib
import subprocess
from pathlib import Path

import pytest

from fardp import pipeline
from fardp.data.episodes import dataset_hash
from lab_helpers import Lab, trial
from lab_stages import STAGE, run_lineage_job


@pytest.fixture
def lab(db_url, tmp_path):
    return Lab(db_url, tmp_path, progress_flush_s=0.0)


def test_a_trial_leads_to_its_job_checkpoints_demos_and_commit(lab, monkeypatch):
    job_id = run_lineage_job(lab, monkeypatch)
    workdir = lab.settings.resolved_artifact_root / "jobs" / str(job_id) / "work"
    trial_id = lab.get(f"/trials?job_id={job_id}").json()["items"][0]["id"]

    r = lab.get(f"/trials/{trial_id}/lineage")
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["trial_id"] == trial_id and body["job"]["job_id"] == job_id
    job = body["job"]
    assert job == lab.get(f"/jobs/{job_id}/lineage").json()
    assert [s["name"] for s in job["stages"]] == ["demos", STAGE]

    # the demos hash is the dataset's, as fardp computes it for the paper tables
    assert job["demos"]["sha256"] == dataset_hash(workdir / "demos" / "demos.zarr")
    assert job["demos"]["episodes"] == 1

    # the checkpoints are the files the stage wrote, by content, each after its parent
    train = job["stages"][1]
    assert [c["step"] for c in train["checkpoints"]] == [5, 10]
    for c in train["checkpoints"]:
        assert c["sha256"] == hashlib.sha256((workdir / c["source_path"]).read_bytes()).hexdigest()
    first, last = train["checkpoints"]
    assert last["parent_id"] == first["id"] and [first["final"], last["final"]] == [False, True]

    # the commit is the checkout the worker imported fardp from
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(pipeline.__file__).parent.parent,
                          capture_output=True, text=True, check=True).stdout.strip()
    assert job["commits"] and job["commits"][0].startswith(head)
    assert {s["commit"] for s in job["stages"]} == set(job["commits"])


def test_another_seed_gives_other_demos_and_a_trial_without_a_job_says_what_it_recorded(lab, monkeypatch):
    a = lab.get(f"/jobs/{run_lineage_job(lab, monkeypatch, seed=1)}/lineage").json()
    b = lab.get(f"/jobs/{run_lineage_job(lab, monkeypatch, seed=2, ckpt_every=100)}/lineage").json()
    assert a["demos"]["sha256"] != b["demos"]["sha256"]

    body = trial(source="real", uid="robotlineage1")
    body["info"] = {"robot": "ur5e", "commit": "abc1234", "checkpoint": "runs/x/stage3/stage3.pt"}
    tid = lab.post("/trials", body).json()["trial"]["id"]
    got = lab.get(f"/trials/{tid}/lineage").json()
    assert got["job"] is None
    assert got["reported"] == {"commit": "abc1234", "checkpoint": "runs/x/stage3/stage3.pt"}


def test_lineage_of_a_missing_job_or_trial_is_a_404(lab):
    assert lab.get("/jobs/999/lineage").status_code == 404
    assert lab.get("/trials/999/lineage").status_code == 404
