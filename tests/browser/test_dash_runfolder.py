"""The job page's download button saves the run folder as a tarball whose members are the folder's."""
from __future__ import annotations

import os
import tarfile

import pytest

from lab_stages import run_lineage_job

pytestmark = pytest.mark.browser


def test_the_job_page_downloads_the_run_folder(dash, page, monkeypatch, tmp_path):
    job_id = run_lineage_job(dash.lab, monkeypatch)
    folder = dash.lab.settings.resolved_artifact_root / "jobs" / str(job_id) / "work"
    dash.sign_in(page, "annotator")
    page.goto(f"{dash.url}/jobs/{job_id}")
    page.wait_for_selector("#job-root[data-ready=true]", timeout=20_000)
    with page.expect_download() as info:
        page.click("#run-download")
    download = info.value
    assert download.suggested_filename == f"job-{job_id}-run.tar.gz"
    saved = tmp_path / download.suggested_filename
    download.save_as(saved)
    with tarfile.open(saved, "r:gz") as tar:
        files = {m.name for m in tar.getmembers() if m.isfile()}
    expected = {f"job-{job_id}/" + os.path.relpath(os.path.join(d, f), folder)
                for d, _, fs in os.walk(folder) for f in fs}
    assert files == expected and any(n.endswith("DONE.json") for n in files)
    assert page.js_errors == []


def test_a_viewer_is_not_offered_the_download(dash, page, monkeypatch):
    job_id = run_lineage_job(dash.lab, monkeypatch)
    dash.sign_in(page, "viewer")
    page.goto(f"{dash.url}/jobs/{job_id}")
    page.wait_for_selector("#job-root[data-ready=true]", timeout=20_000)
    assert page.is_hidden("#run-download")
