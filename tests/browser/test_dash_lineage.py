"""The trial page and the job page show the lineage chain: trial → job → stages → checkpoints (sha256) →
demo dataset hash → commit, from a job the worker's runner ran (stand-in stages)."""
from __future__ import annotations

import pytest

from lab_stages import STAGE, run_lineage_job

pytestmark = pytest.mark.browser


def test_the_trial_page_shows_the_chain_down_to_the_commit(dash, page, monkeypatch):
    job_id = run_lineage_job(dash.lab, monkeypatch)
    lineage = dash.lab.get(f"/jobs/{job_id}/lineage").json()
    trial_id = dash.lab.get(f"/trials?job_id={job_id}").json()["items"][0]["id"]
    dash.sign_in(page, "viewer")
    page.goto(f"{dash.url}/trials/{trial_id}")
    page.wait_for_selector("#trial-root[data-ready=true]", timeout=20_000)
    links = page.eval_on_selector_all("#lineage .lineage-link", "xs => xs.map(x => x.dataset.link)")
    assert links == ["trial", "job", "stages", "demos", "commit"]
    assert page.get_attribute("#lineage [data-link=job] a", "href") == f"/jobs/{job_id}"
    final = lineage["stages"][1]["checkpoints"][-1]
    shown = page.get_attribute(f'#lineage li[data-stage="{STAGE}"] a', "data-sha256")
    assert shown == final["sha256"]
    assert page.get_attribute("#lineage [data-link=demos] .mono", "data-sha256") == lineage["demos"]["sha256"]
    assert lineage["commits"][0][:12] in page.text_content("#lineage [data-link=commit]")

    page.click("#lineage [data-link=job] a")  # the job page shows the same chain, from the job down
    page.wait_for_selector("#job-root[data-ready=true]", timeout=20_000)
    page.wait_for_selector("#lineage [data-link=commit]")
    links = page.eval_on_selector_all("#lineage .lineage-link", "xs => xs.map(x => x.dataset.link)")
    assert links == ["job", "stages", "demos", "commit"]
    assert page.get_attribute(f'#lineage li[data-stage="{STAGE}"] a', "data-sha256") == final["sha256"]
    assert page.js_errors == []
