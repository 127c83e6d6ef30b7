"""Issue 43: no file leaves the server through a job. A job reads datasets only under the lab's data folder and
the folders an admin lists in FARDP_DATASET_DIRS (anything else is a 422 at submit naming the key and the
setting, in a grid's override sets too), a dataset holding a symlink is refused rather than followed (so the
run tarball never carries the linked file), and a failed job shows viewers no traceback and no server path."""
from __future__ import annotations

import io
import tarfile

import pytest

from fardp.data.synthetic import write_two_mode_dataset
from lab_helpers import Lab

SECRET = "root:hunter2-not-for-you"


@pytest.fixture
def allowed(tmp_path):
    d = tmp_path / "datasets"
    d.mkdir()
    return d


@pytest.fixture
def lab(sqlite_url, tmp_path, allowed):
    return Lab(sqlite_url, tmp_path / "lab", dataset_dirs=str(allowed), progress_flush_s=0.0)


def _submit(lab, *overrides, stages=("demos",)):
    return lab.post("/jobs", {"task": "dual_button_press", "stages": list(stages), "overrides": list(overrides)})


def _refused(r, key):
    assert r.status_code == 422, r.text
    body = r.json()
    assert body["field"] == "overrides" and key in body["detail"] and "FARDP_DATASET_DIRS" in body["detail"]
    assert SECRET not in r.text
    return body


def test_a_dataset_outside_the_allowed_folders_or_missing_is_refused_at_submit(lab, tmp_path, allowed):
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    (outside / "passwd").write_text(SECRET)
    for value in ("/etc", str(outside), str(allowed / ".." / "elsewhere"), str(allowed / "missing.zarr"),
                  "relative/to/cwd", "~/x.zarr"):
        body = _refused(_submit(lab, f"demos.dataset={value}"), "demos.dataset")
        assert body["errors"][0]["key"] == "demos.dataset" and body["errors"][0]["override"] == 0
    # the answer is the same whether the outside path exists or not: the API is no oracle of the server's disk
    a = _submit(lab, "demos.dataset=/etc").json()["detail"]
    b = _submit(lab, "demos.dataset=/no/such/folder").json()["detail"]
    assert a.replace("/etc", "X") == b.replace("/no/such/folder", "X")
    # a link inside an allowed folder that leads out of it is judged by where it leads
    (allowed / "sneaky.zarr").symlink_to(outside)
    _refused(_submit(lab, f"demos.dataset={allowed / 'sneaky.zarr'}"), "demos.dataset")
    # the other path-valued key: a file, not the server's
    _refused(_submit(lab, f"eval.latency_profile={outside / 'passwd'}", stages=("eval",)), "eval.latency_profile")
    assert lab.get("/jobs").json()["total"] == 0
    # inside: accepted (an allowed folder, and the lab's own data folder)
    write_two_mode_dataset(allowed / "ok.zarr", episodes=2, seconds=1.0)
    assert _submit(lab, f"demos.dataset={allowed / 'ok.zarr'}").status_code == 201
    own = lab.settings.resolved_data_dir / "mine.zarr"
    write_two_mode_dataset(own, episodes=2, seconds=1.0)
    assert _submit(lab, f"demos.dataset={own}").status_code == 201


def test_a_grid_override_set_naming_an_outside_dataset_is_refused(lab):
    grid = {"methods": ["fardp"], "tasks": ["dual_button_press"], "override_sets": [[], ["demos.dataset=/etc"]],
            "trials": 2, "stages": ["demos"]}
    r = lab.post("/experiments", {"name": "g", "grid": grid})
    assert r.status_code == 422, r.text
    assert r.json()["field"] == "grid.override_sets" and "override_sets[1]" in r.json()["detail"]
    assert "demos.dataset" in r.json()["detail"] and "FARDP_DATASET_DIRS" in r.json()["detail"]


def test_a_symlink_in_a_dataset_is_not_followed_into_the_run_tarball(lab, tmp_path, allowed):
    from backend.worker.runner import run_job_attempt

    secret = tmp_path / "outside" / "passwd"
    secret.parent.mkdir()
    secret.write_text(SECRET)
    dataset = write_two_mode_dataset(allowed / "arm.zarr", episodes=2, seconds=1.0)
    (dataset / "notes.txt").symlink_to(secret)  # the exfiltration: a link to a file outside the lab
    r = _submit(lab, f"demos.dataset={dataset}")
    assert r.status_code == 201, r.text
    job_id = r.json()["id"]
    assert run_job_attempt(lab.settings, job_id, 1) == "failed"

    tarball = lab.client.get(f"/api/v1/jobs/{job_id}/run.tar.gz", headers=lab.h("annotator"))
    if tarball.status_code == 200:  # the run folder exists (the job wrote its spec): the secret is not in it
        with tarfile.open(fileobj=io.BytesIO(tarball.content), mode="r:gz") as tar:
            for m in tar.getmembers():
                assert not (m.isfile() and SECRET.encode() in tar.extractfile(m).read()), m.name
    assert SECRET not in tarball.text

    # the viewer reads why, without the traceback and without the server's paths; the admin reads everything
    seen = lab.get(f"/jobs/{job_id}", role="viewer").json()
    assert seen["status"] == "failed" and "symbolic link" in seen["message"]
    for field in ("message", "error", "log_tail"):
        text = seen[field] or ""
        assert "Traceback" not in text and 'File "' not in text, field
        assert str(tmp_path) not in text and "/work" not in text and "site-packages" not in text, (field, text)
    listed = lab.get("/jobs", role="viewer").json()["items"][0]
    assert str(tmp_path) not in (listed["message"] + (listed["error"] or ""))
    full = lab.get(f"/jobs/{job_id}", role="admin").json()
    assert "Traceback" in full["error"] and str(dataset) in full["error"]


def test_the_copied_dataset_keeps_no_link_even_when_one_appears_during_the_copy(tmp_path, monkeypatch):
    """The race: a link made after the check is copied as a link (never followed) and then refused."""
    import shutil
    from types import SimpleNamespace

    from fardp.data import given_demos
    from fardp.data.episodes import EpisodeError

    secret = tmp_path / "passwd"
    secret.write_text(SECRET)
    src = write_two_mode_dataset(tmp_path / "arm.zarr", episodes=2, seconds=1.0)
    real_copytree = shutil.copytree

    def copy_after_a_swap(*args, **kw):
        if not (src / "late.txt").is_symlink():
            (src / "late.txt").symlink_to(secret)
        return real_copytree(*args, **kw)

    monkeypatch.setattr(given_demos.shutil, "copytree", copy_after_a_swap)
    hooks = SimpleNamespace(check_cancel=lambda: None, on_progress=lambda *a: None, on_log=lambda *a: None)
    cfg = SimpleNamespace(demos=SimpleNamespace(dataset=str(src)))
    with pytest.raises(EpisodeError, match="symbolic link"):
        given_demos.run_stage(SimpleNamespace(task="dual_button_press"), tmp_path / "run", hooks, cfg)
    for path in (tmp_path / "run").rglob("*"):
        assert not (path.is_file() and SECRET in path.read_text(errors="ignore")), path


def test_the_worker_checks_the_paths_again_under_its_own_settings(lab, allowed):
    """A job queued while a folder was allowed, run after an admin delisted it: it fails before reading it."""
    from backend.worker.runner import run_job_attempt

    dataset = write_two_mode_dataset(allowed / "arm.zarr", episodes=2, seconds=1.0)
    job_id = _submit(lab, f"demos.dataset={dataset}").json()["id"]
    delisted = lab.settings.model_copy(update={"dataset_dirs": ""})
    assert run_job_attempt(delisted, job_id, 1) == "failed"
    job = lab.get(f"/jobs/{job_id}", role="admin").json()
    assert "FARDP_DATASET_DIRS" in job["message"] and job["stages"][0]["status"] != "succeeded"
    assert not list(lab.settings.resolved_artifact_root.rglob("demos.zarr"))
