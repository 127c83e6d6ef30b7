"""A job's run folder as a tarball: every file, folder and inside symlink of the folder comes back with its
bytes, nothing outside the folder does, it is streamed in chunks, and a folder that is gone is a 404."""
from __future__ import annotations

import io
import os
import shutil
import tarfile

import pytest

from lab_helpers import Lab
from lab_stages import run_lineage_job


@pytest.fixture
def lab(sqlite_url, tmp_path):
    return Lab(sqlite_url, tmp_path / "lab", progress_flush_s=0.0)


def _forget_stored_run(lab, job_id) -> None:
    """The store no longer lists the run (a job that ran before the store kept run folders): the download reads
    the folder on this machine's disk, the path these tests check."""
    from sqlalchemy import delete

    from backend.artifacts.models import RunFile

    with lab.app.state.session_factory() as s:
        s.execute(delete(RunFile).where(RunFile.job_id == job_id))
        s.commit()


def _download(lab, job_id, role="annotator"):
    return lab.client.get(f"/api/v1/jobs/{job_id}/run.tar.gz", headers=lab.h(role))


def test_the_tarball_is_the_run_as_the_store_holds_it(lab, monkeypatch, tmp_path):
    """A run the store lists comes from the store (where the API reads it when the workers are other machines):
    every file the run wrote, byte for byte; what is dropped into a worker's scratch later is not part of it."""
    from sqlalchemy import select

    from backend.artifacts.models import RunFile

    job_id = run_lineage_job(lab, monkeypatch)
    folder = lab.settings.resolved_artifact_root / "jobs" / str(job_id) / "work"
    (folder / "escape").symlink_to(tmp_path)
    (folder / "stray.txt").write_text("written after the run")
    r = _download(lab, job_id)
    assert r.status_code == 200, r.text
    with lab.app.state.session_factory() as s:
        stored = {f.path for f in s.scalars(select(RunFile).where(RunFile.job_id == job_id))}
    assert "config.yaml" in stored and any(p.endswith("DONE.json") for p in stored)
    with tarfile.open(fileobj=io.BytesIO(r.content), mode="r:gz") as tar:
        files = {os.path.relpath(m.name, f"job-{job_id}"): tar.extractfile(m).read() for m in tar if m.isfile()}
    assert set(files) == stored
    assert all(files[p] == (folder / p).read_bytes() for p in stored)


def test_the_tarball_holds_the_run_folder_and_nothing_outside_it(lab, monkeypatch, tmp_path):
    """A run folder the store does not list (a job that ran before the store kept run folders) is read from
    this machine's disk, nothing outside it."""
    from sqlalchemy import delete

    from backend.artifacts.models import RunFile

    job_id = run_lineage_job(lab, monkeypatch)
    with lab.app.state.session_factory() as s:
        s.execute(delete(RunFile).where(RunFile.job_id == job_id))
        s.commit()
    folder = lab.settings.resolved_artifact_root / "jobs" / str(job_id) / "work"
    secret = tmp_path / "secret.txt"
    secret.write_text("not part of any run")
    (folder / "escape").symlink_to(secret)  # a link out of the folder: left out
    (folder / "escape_dir").symlink_to(tmp_path)
    (folder / "latest").symlink_to("train_test")  # a link inside: kept as a link

    r = _download(lab, job_id)
    assert r.status_code == 200, r.text
    assert r.headers["content-type"] == "application/gzip"
    assert f'filename="job-{job_id}-run.tar.gz"' in r.headers["content-disposition"]
    assert r.headers["x-left-out"] == "2"
    with tarfile.open(fileobj=io.BytesIO(r.content), mode="r:gz") as tar:
        got = {m.name: m for m in tar.getmembers()}
        on_disk = {f"job-{job_id}"}
        for dirpath, dirnames, filenames in os.walk(folder):
            for name in dirnames + filenames:
                on_disk.add(f"job-{job_id}/" + os.path.relpath(os.path.join(dirpath, name), folder))
        assert set(got) == on_disk - {f"job-{job_id}/escape", f"job-{job_id}/escape_dir"}
        for name, m in got.items():
            path = folder / os.path.relpath(name, f"job-{job_id}")
            if m.isfile():
                assert tar.extractfile(m).read() == path.read_bytes(), name
            elif m.issym():
                assert path.is_symlink() and m.linkname == "train_test"
            else:
                assert m.isdir() and path.is_dir(), name
        assert any(n.endswith("ckpt_10.json") for n in got) and any("demos.zarr" in n for n in got)
        assert b"not part of any run" not in r.content
        tar.extractall(tmp_path / "out", filter="data")  # what a careful reader accepts: nothing escapes


def test_roles_and_a_folder_that_is_gone(lab, monkeypatch, tmp_path):
    job_id = run_lineage_job(lab, monkeypatch)
    assert _download(lab, job_id, "viewer").status_code == 403
    assert _download(lab, job_id, "admin").status_code == 200
    assert _download(lab, 999).status_code == 404
    never_ran = lab.post("/jobs", {"task": "dual_button_press", "stages": ["demos"]}).json()["id"]
    r = _download(lab, never_ran)
    assert r.status_code == 404 and "gone" in r.json()["detail"]
    folder = lab.settings.resolved_artifact_root / "jobs" / str(job_id) / "work"
    shutil.rmtree(folder)  # the worker's scratch is gone: the store still holds the run
    assert _download(lab, job_id).status_code == 200
    from sqlalchemy import delete

    from backend.artifacts.models import RunFile

    with lab.app.state.session_factory() as s:  # a run the store does not list, and no folder either
        s.execute(delete(RunFile).where(RunFile.job_id == job_id))
        s.commit()
    assert _download(lab, job_id).status_code == 404
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    folder.symlink_to(elsewhere)  # the run folder itself swapped for a link out of the store
    r = _download(lab, job_id)
    assert r.status_code == 409 and "leaves the artifact store" in r.json()["detail"]


def test_the_archive_is_streamed_in_chunks(tmp_path):
    from backend.runfolder.tarball import CHUNK, plan, stream_tar_gz

    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "big.bin").write_bytes(os.urandom(5 * CHUNK))  # incompressible
    members, left_out = plan(tmp_path / "run", "job-1")
    chunks = list(stream_tar_gz(members))
    assert left_out == [] and len(chunks) >= 5
    assert max(len(c) for c in chunks) <= 2 * CHUNK  # never the whole archive at once
    with tarfile.open(fileobj=io.BytesIO(b"".join(chunks)), mode="r:gz") as tar:
        assert tar.extractfile("job-1/big.bin").read() == (tmp_path / "run" / "big.bin").read_bytes()


def _swap_for_a_link(folder, outside):
    """What a racing writer does between the walk and the read: the folder becomes a link to ``outside``."""
    folder.rename(folder.with_name(folder.name + ".moved"))
    folder.symlink_to(outside, target_is_directory=True)


def test_a_parent_folder_swapped_for_a_link_after_the_walk_is_not_followed(tmp_path):
    """Issue 43: O_NOFOLLOW on the last component alone let RUN/sub -> /elsewhere put /elsewhere/file in."""
    from backend.runfolder.tarball import plan, stream_tar_gz

    run = tmp_path / "run"
    (run / "stage1" / "deep").mkdir(parents=True)
    (run / "stage1" / "deep" / "passwd").write_text("the run's own file")
    (run / "top.txt").write_text("top")
    outside = tmp_path / "etc"
    (outside / "deep").mkdir(parents=True)
    (outside / "deep" / "passwd").write_text("root:hunter2-not-for-you")
    members, _ = plan(run, "job-1")
    _swap_for_a_link(run / "stage1", outside)  # a parent of the file, not the file
    data = b"".join(stream_tar_gz(members))
    assert b"hunter2" not in data
    with tarfile.open(fileobj=io.BytesIO(data), mode="r:gz") as tar:
        names = tar.getnames()
        assert "job-1/top.txt" in names and "job-1/stage1/deep/passwd" not in names
        assert tar.extractfile("job-1/top.txt").read() == b"top"
    # the deeper level too: RUN/stage1/deep swapped while RUN/stage1 stays a real folder
    (run / "stage1").unlink()
    (run / "stage1.moved").rename(run / "stage1")
    members, _ = plan(run, "job-1")
    _swap_for_a_link(run / "stage1" / "deep", outside / "deep")
    assert b"hunter2" not in b"".join(stream_tar_gz(members))


def test_the_download_does_not_follow_a_folder_swapped_during_it(lab, monkeypatch, tmp_path):
    from backend.runfolder import endpoints
    from backend.runfolder.tarball import plan as real_plan

    job_id = run_lineage_job(lab, monkeypatch)
    _forget_stored_run(lab, job_id)
    folder = lab.settings.resolved_artifact_root / "jobs" / str(job_id) / "work"
    stage = folder / "train_test"
    outside = tmp_path / "outside"
    outside.mkdir()
    for f in stage.iterdir():  # the same names, foreign bytes
        if f.is_file():
            (outside / f.name).write_text("root:hunter2-not-for-you")

    def plan_then_swap(root, prefix):
        planned = real_plan(root, prefix)
        _swap_for_a_link(stage, outside)  # between the walk and the streamed reads
        return planned

    monkeypatch.setattr(endpoints, "plan", plan_then_swap)
    r = _download(lab, job_id)
    assert r.status_code == 200, r.text
    assert b"hunter2" not in r.content
    with tarfile.open(fileobj=io.BytesIO(r.content), mode="r:gz") as tar:
        assert not [n for n in tar.getnames() if n.startswith(f"job-{job_id}/train_test/") and
                    tar.getmember(n).isfile()]
