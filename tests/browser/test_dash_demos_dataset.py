"""The job form takes an existing episode dataset (e.g. from `fardp import lerobot`) as the demos: the
field becomes the job's ``demos.dataset`` override, beside the overrides typed in the text box. The dataset
lies in the lab's data folder: a job may read no other (issue 43, ``backend.jobs.paths``)."""
from __future__ import annotations

import pytest

pytestmark = pytest.mark.browser


def test_the_demos_dataset_field_becomes_the_jobs_demos_override(dash, page):
    dataset = dash.lab.settings.resolved_data_dir / "arm.zarr"
    dataset.mkdir()
    dash.sign_in(page, "annotator")
    page.goto(f"{dash.url}/jobs")
    page.wait_for_selector("body[data-ready=true]")
    page.wait_for_function("() => document.getElementById('config-preview').textContent.length > 0")
    page.fill('input[name="demos_dataset"]', f"  {dataset} ")
    page.fill('textarea[name="overrides"]', "stage1.optim.steps=5")
    page.click("#job-form button[type=submit]")
    page.wait_for_url(f"{dash.url}/jobs/*")
    job = dash.lab.get(f"/jobs/{int(page.url.rsplit('/', 1)[1])}").json()
    assert job["overrides"] == ["stage1.optim.steps=5", f"demos.dataset={dataset}"]
    assert job["config"]["demos"]["dataset"] == str(dataset)  # resolved by the API like any override
