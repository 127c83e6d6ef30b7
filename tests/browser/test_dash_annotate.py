"""Annotating real-robot trials with the keyboard only: the results table follows the newest
annotation, the history lists it, and save moves on to the next unannotated trial."""
from __future__ import annotations

import pytest

from lab_dash import trial_payload

pytestmark = pytest.mark.browser


def _button_cell(page) -> str:
    page.wait_for_selector("#table-I")
    return page.text_content('#table-I tr[data-method="fardp"] td[data-task="dual_button_press"] .kn')


def test_annotate_with_the_keyboard_updates_results_and_history(dash, page):
    first = dash.upload(trial_payload(source="real", outcome="success", lane="left"))
    second = dash.upload(trial_payload(source="real", outcome="success", lane="right", seed=1))
    dash.upload(trial_payload(source="sim", outcome="success"))  # must never show in the real table
    dash.sign_in(page, "annotator")
    page.goto(f"{dash.url}/results?source=real")
    assert _button_cell(page) == "2/2"

    page.goto(f"{dash.url}/trials/{first}")
    page.wait_for_selector("#trial-root[data-ready=true]")
    for key in ("f", "1", "e", "n"):  # failure, lost contact, middle-left lane, focus the note
        page.keyboard.press(key)
    page.keyboard.type("slipped off the button")
    page.keyboard.press("Escape")
    page.keyboard.press("Enter")  # save and go to the next unannotated trial
    page.wait_for_url(f"{dash.url}/trials/{second}")

    page.goto(f"{dash.url}/results?source=real")
    assert _button_cell(page) == "1/2"
    page.check('input[name="source"][value="sim"]')
    page.wait_for_function("() => document.querySelector('#table-I .badge').textContent === 'sim'")
    assert _button_cell(page) == "1/1"

    page.goto(f"{dash.url}/trials/{first}")
    page.wait_for_selector("#trial-root[data-ready=true]")
    newest = page.text_content("#annotation-history li.current")
    assert "failure" in newest and "lost_contact" in newest and "middle_left" in newest
    assert "slipped off the button" in newest and "annotator-user" in newest
    history = dash.lab.get(f"/trials/{first}/annotations").json()
    assert [(a["outcome"], a["failure_category"], a["lane"]) for a in history] == [
        ("failure", "lost_contact", "middle_left")]
    assert page.js_errors == []
