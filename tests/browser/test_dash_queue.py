"""Annotating from the queue: the queue page lists the unannotated real trials (filtered); "Save & next" walks
that queue; each trial's form starts empty (never the previous trial's values); overriding the simulator's
verdict needs an explicit confirmation; the trial page shows the abort reason and a rehearsal's origin."""
from __future__ import annotations

import pytest

from lab_dash import trial_payload

pytestmark = pytest.mark.browser


def _checked(page) -> list[str]:
    return page.eval_on_selector_all("#annotation-form input:checked", "xs => xs.map(x => `${x.name}=${x.value}`)")


def test_annotate_from_the_queue(dash, page):
    first = dash.upload(trial_payload(source="real", outcome="failure", lane=None, seed=1))
    second = dash.upload(trial_payload(source="real", outcome="failure", lane=None, seed=2,
                                       abort_reason="safety: contact wrench 41 N over the 30 N limit",
                                       failure_category="other"))
    other_task = dash.upload(trial_payload(source="real", task="dual_switch_toggle", seed=3))
    dash.upload(trial_payload(source="sim"))  # judged by the simulator: never in the queue
    dash.upload(trial_payload(source="rehearsal"))

    dash.sign_in(page, "annotator")
    page.goto(f"{dash.url}/annotate?task=dual_button_press")
    page.wait_for_selector("body[data-ready=true]")
    listed = page.eval_on_selector_all("#queue-table tbody tr", "rows => rows.map(r => Number(r.dataset.trialId))")
    assert listed == [first, second]
    assert "2 unannotated real trials" in page.text_content("#queue-total")
    page.click("#queue-start")
    page.wait_for_url(f"{dash.url}/trials/{first}?queue=1&task=dual_button_press")
    page.wait_for_selector("#trial-root[data-ready=true]")
    assert _checked(page) == []  # not the run's provisional "failure": nobody chose it yet
    assert "the run reported: failure" in page.text_content("#run-reported")
    page.keyboard.press("Enter")  # nothing chosen: refused in place
    assert "choose an outcome" in page.text_content('[data-error-for="outcome"]')
    assert dash.lab.get(f"/trials/{first}/annotations").json() == []
    for key in ("s", "r"):  # success, left lane
        page.keyboard.press(key)
    page.keyboard.press("Enter")
    page.wait_for_url(f"{dash.url}/trials/{second}?queue=1&task=dual_button_press")
    page.wait_for_selector("#trial-root[data-ready=true]")
    assert _checked(page) == []  # the previous trial's success / left is not carried over
    assert "safety: contact wrench 41 N" in page.text_content("#trial-facts")  # the abort reason
    for key in ("f", "2", "x"):  # failure, wrong contact location, no lane
        page.keyboard.press(key)
    page.keyboard.press("Enter")
    page.wait_for_selector("#save-status:has-text('no unannotated real trials left')")
    assert page.url.endswith(f"/trials/{second}?queue=1&task=dual_button_press")  # the filtered queue is done

    assert [(a["outcome"], a["lane"]) for a in dash.lab.get(f"/trials/{first}/annotations").json()] == [
        ("success", "left")]
    assert [(a["outcome"], a["failure_category"]) for a in dash.lab.get(f"/trials/{second}/annotations").json()] == [
        ("failure", "wrong_contact_location")]
    page.goto(f"{dash.url}/annotate")
    page.wait_for_selector("body[data-ready=true]")
    assert page.eval_on_selector_all("#queue-table tbody tr", "rows => rows.map(r => Number(r.dataset.trialId))") \
        == [other_task]
    assert page.js_errors == []


def test_overriding_the_simulator_needs_confirmation_and_rehearsals_say_so(dash, page):
    rehearsal = dash.upload(trial_payload(source="rehearsal", outcome="success", info={"robot": "sim"}))
    dash.sign_in(page, "annotator")
    page.goto(f"{dash.url}/trials/{rehearsal}")
    page.wait_for_selector("#trial-root[data-ready=true]")
    assert "Rehearsal" in page.text_content("#trial-origin") and page.is_visible("#trial-origin")
    assert "the simulator judged: success" in page.text_content("#run-reported")
    page.keyboard.press("f")
    page.keyboard.press("1")
    page.keyboard.press("Enter")
    page.wait_for_selector("#override-confirm:not([hidden])")
    assert "judged this trial success" in page.text_content("#override-text")
    assert dash.lab.get(f"/trials/{rehearsal}/annotations").json() == []
    page.click("#keep-judged")  # nothing stored, the form starts over
    assert _checked(page) == [] and dash.lab.get(f"/trials/{rehearsal}/annotations").json() == []
    page.keyboard.press("f")
    page.keyboard.press("1")
    page.keyboard.press("Enter")
    page.click("#confirm-override")
    page.wait_for_function("() => document.querySelector('#annotation-history li.current')")
    assert [a["outcome"] for a in dash.lab.get(f"/trials/{rehearsal}/annotations").json()] == ["failure"]

    legacy = dash.upload(trial_payload(source="real", info={"robot": "sim"}))
    page.goto(f"{dash.url}/trials/{legacy}")
    page.wait_for_selector("#trial-root[data-ready=true]")
    assert "came from --robot sim" in page.text_content("#trial-origin")
    assert page.js_errors == []


def test_rehearsals_have_their_own_results_table(dash, page):
    dash.upload(trial_payload(source="real", outcome="success"))
    dash.upload(trial_payload(source="rehearsal", outcome="failure"))
    dash.sign_in(page, "viewer")
    page.goto(f"{dash.url}/results?source=rehearsal")
    page.wait_for_function("() => document.querySelector('#table-I .badge')?.textContent === 'rehearsal'")
    assert page.text_content('#table-I tr[data-method="fardp"] td[data-task="dual_button_press"] .kn') == "0/1"
    page.goto(f"{dash.url}/results?source=real")
    page.wait_for_function("() => document.querySelector('#table-I .badge')?.textContent === 'real'")
    assert page.text_content('#table-I tr[data-method="fardp"] td[data-task="dual_button_press"] .kn') == "1/1"
    assert page.js_errors == []
