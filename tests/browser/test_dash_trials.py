"""The trials browser keeps its filters, sort and page in the URL, so a link opens the same view."""
from __future__ import annotations

import pytest

from lab_helpers import trial

pytestmark = pytest.mark.browser


def test_filters_sort_and_pages_live_in_the_url(dash, page):
    lanes = ["left"] * 55 + ["right"] * 3
    r = dash.lab.post("/trials/bulk", {"trials": [trial(source="real", lane=lane, channels=1, n=10, duration_s=i)
                                                  for i, lane in enumerate(lanes)]
                                       + [trial(source="sim", lane="left", channels=1, n=10)]})
    assert r.status_code == 201, r.text
    dash.sign_in(page, "viewer")
    page.goto(f"{dash.url}/trials?source=real&lane=left&sort=-duration_s")
    page.wait_for_function("() => document.querySelectorAll('#trial-table tbody tr').length === 50")
    assert page.input_value('select[name="lane"]') == "left" and page.input_value('select[name="source"]') == "real"
    assert page.text_content("#page-info") == "1–50 of 55"
    durations = page.eval_on_selector_all("#trial-table tbody tr td:nth-child(8)", "tds => tds.map(t => parseFloat(t.textContent))")
    assert durations == sorted(durations, reverse=True) and durations[0] == 54
    page.click("#next")
    page.wait_for_function("() => document.getElementById('page-info').textContent === '51–55 of 55'")
    assert "offset=50" in page.url
    shared = page.url
    page.goto(shared)  # the link alone restores the view
    page.wait_for_function("() => document.getElementById('page-info').textContent === '51–55 of 55'")
    page.select_option('select[name="lane"]', "right")
    page.wait_for_function("() => document.getElementById('page-info').textContent === '1–3 of 3'")
    assert "lane=right" in page.url and "offset" not in page.url
    assert page.js_errors == []
