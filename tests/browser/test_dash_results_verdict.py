"""The results page's "as judged" / "as annotated" toggle: an overridden simulator verdict changes the cell,
the URL keeps the choice, and the JSON twin asks the API for the same verdict."""
from __future__ import annotations

import pytest

from lab_dash import trial_payload

pytestmark = pytest.mark.browser

CELL = '#table-I tr[data-method="fardp"] td[data-task="dual_button_press"] .kn'


def test_the_toggle_switches_between_the_judged_and_the_annotated_outcome(dash, page):
    ids = [dash.upload(trial_payload(source="sim", outcome="success", seed=s)) for s in range(3)]
    r = dash.lab.post(f"/trials/{ids[0]}/annotations", {"outcome": "failure", "failure_category": "lost_contact",
                                                         "confirm_override": True})
    assert r.status_code == 201, r.text
    dash.sign_in(page, "viewer")
    page.goto(f"{dash.url}/results?source=sim")
    page.wait_for_selector(CELL)
    assert page.is_checked('input[name="verdict"][value="annotated"]')  # the default, as before
    assert page.text_content(CELL) == "2/3"

    page.check('input[name="verdict"][value="judged"]')
    page.wait_for_function(f"() => document.querySelector('{CELL}')?.textContent === '3/3'")
    assert "verdict=judged" in page.url
    assert "verdict=judged" in page.get_attribute("#json-twin", "href")
    assert "as the simulator or robot judged" in page.text_content("#source-banner")

    page.reload()  # the choice lives in the URL
    page.wait_for_selector(CELL)
    assert page.is_checked('input[name="verdict"][value="judged"]') and page.text_content(CELL) == "3/3"
    page.check('input[name="verdict"][value="annotated"]')
    page.wait_for_function(f"() => document.querySelector('{CELL}')?.textContent === '2/3'")
    assert page.js_errors == []
