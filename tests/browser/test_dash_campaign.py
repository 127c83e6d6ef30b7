"""Issue 41: the campaign page of the imported re-test shows Tables I-III and the ablations in the docs' order,
FA-RDP and its Eq. 3 variant as two rows with their own cells, each claim's verdict, and the per-trial download."""
from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

pytestmark = pytest.mark.browser
REPO = Path(__file__).resolve().parents[2]


def test_the_campaign_page_shows_fardp_and_its_eq3_variant_apart(dash, page):
    from backend.campaigns.imports import import_into_campaign

    with dash.lab.app.state.session_factory() as s:
        import_into_campaign(s, REPO / "benchmarks" / "results" / "retest_v4.json", REPO / "campaigns" / "retest_v4.yaml")
        s.commit()
    dash.sign_in(page, "viewer")
    page.goto(f"{dash.url}/campaigns/retest_v4")
    table = "#table-final-ablations"
    # the page's verdicts run every claim's tests (bootstrap intervals included) over 3,300 trials: seconds
    page.wait_for_selector(f'{table} tr[data-row="fardp_eq3"]', timeout=90_000)
    rows = page.eval_on_selector_all(f"{table} tbody tr", "trs => trs.map(t => t.dataset.row)")
    assert rows == ["implicit_rdp", "wrench_blind", "fardp", "fardp_eq3"]
    box = 'td[data-task="dual_box_flip"] .kn'
    assert page.text_content(f'{table} tr[data-row="fardp"] {box}') == "30/100"
    assert page.text_content(f'{table} tr[data-row="fardp_eq3"] {box}') == "5/100"
    assert page.text_content(f'{table} tr[data-row="fardp_eq3"] th') == "FA-RDP, Eq. 3 loss (no Min-SNR)"
    heads = page.eval_on_selector_all("#table-final-I thead th", "ths => ths.map(t => t.textContent)")
    assert heads == ["row", "Box", "Switch", "Button"]
    assert "[22–40%]" in page.text_content(f'#table-final-I tr[data-row="fardp"] td[data-task="dual_box_flip"]')
    verdicts = page.eval_on_selector_all("#campaign-verdicts li", "lis => lis.map(l => l.textContent)")
    assert any(v.startswith("SUPPORTED Ablation: FA-RDP (Min-SNR) vs FA-RDP (Eq. 3 loss)") for v in verdicts)
    assert any(v.startswith("UNDECIDED Table I: FA-RDP > ImplicitRDP") and "needs about 2383 trials" in v
               for v in verdicts)
    # the forest plot: a marker per comparison at its difference, with the interval the verdict used
    page.wait_for_function("document.getElementById('campaign-claims-plot').data !== undefined")
    plot = page.evaluate("""() => { const d = document.getElementById('campaign-claims-plot').data;
        return d.map(t => ({name: t.name, y: t.y, x: t.x, lo: t.error_x.arrayminus, hi: t.error_x.array})); }""")
    assert [t["name"] for t in plot] == ["final block"]  # the re-test has one block
    final = {y: (x, lo, hi) for y, x, lo, hi in zip(plot[0]["y"], plot[0]["x"], plot[0]["lo"], plot[0]["hi"])}
    x, lo, hi = final["Table I: FA-RDP > ImplicitRDP"]
    assert round(x, 1) == -2.3 and round(x - lo, 1) == -10.0 and round(x + hi, 1) == 5.3  # docs/results.md's
    assert "Fig. 8: HF-distilled alone covers fewer lanes than FA-RDP" not in final  # no difference in points
    assert page.get_attribute("#campaign-trials", "href").endswith("/campaigns/retest_v4/trials.jsonl")
    assert page.text_content("#campaign-counts").startswith("33 cells: 33 done")
    assert page.js_errors == []


def test_the_campaign_page_names_the_part_of_the_spec_the_last_submission_ran(dash, page):
    """A campaign submitted a part at a time (--rows/--tasks/--train-seeds) says which part on its page, beside the
    cells that wait outside it; a whole submission says nothing of a scope."""
    spec = textwrap.dedent("""
        name: tiny
        protocol: v2
        preset: tiny
        tasks: [dual_button_press]
        rows:
          fardp: {method: fardp}
          hf_alone: {method: hf_alone, shares: fardp}
        train_seeds: [0, 1]
        blocks:
          final: {start: 30000, trials: 10}
    """)
    r = dash.lab.post("/campaigns", {"spec": spec, "scope": {"rows": ["hf_alone"], "tasks": ["dual_button_press"],
                                                              "train_seeds": [1]}})
    assert r.status_code == 201, r.text
    dash.sign_in(page, "viewer")
    page.goto(f"{dash.url}/campaigns/tiny")
    page.wait_for_selector('#campaign-cells tbody tr[data-row="fardp"]')
    assert page.text_content("#campaign-scope") == (
        "The last submission ran a part of the spec: rows hf_alone; tasks dual_button_press; training seeds 1. "
        "The other cells wait for a submission that names them.")
    assert "not in the scope of the last submission" in page.text_content(
        '#campaign-cells tbody tr[data-row="fardp"]')
    r = dash.lab.post("/campaigns", {"spec": spec})  # the whole spec: no scope any more
    assert r.status_code in (200, 201), r.text
    page.reload()
    page.wait_for_selector('#campaign-cells tbody tr[data-row="fardp"]')
    assert page.is_hidden("#campaign-scope")
    assert page.js_errors == []
