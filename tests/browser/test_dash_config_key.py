"""Issue 22: a results cell that pools trials of different configs is flagged on the page; grouping by
config key splits it."""
from __future__ import annotations

import pytest

from lab_helpers import trial

pytestmark = pytest.mark.browser


def test_a_mixed_config_cell_is_flagged_and_grouping_splits_it(dash, page):
    body = [trial(method="fardp", outcome="success", channels=1, n=5, config={"stage2": {"tau": 3.5}})
            for _ in range(3)]
    body += [trial(method="fardp", outcome="failure", channels=1, n=5, config={"stage2": {"tau": 1.0}})
             for _ in range(5)]
    body += [trial(method="dp", outcome="failure", channels=1, n=5, config={"stage2": {"tau": 3.5}})]
    assert dash.lab.post("/trials/bulk", {"trials": body}).status_code == 201
    dash.sign_in(page, "viewer")
    page.goto(f"{dash.url}/results")
    cell = '#table-I tr[data-method="fardp"] td[data-n="8"]'
    page.wait_for_selector(cell)
    assert "mixes 2 configs" in page.text_content(cell)  # the pooled 3/8 says what it pools
    assert page.query_selector('#table-I tr[data-method="dp"] .mixed-flag') is None
    # the grouped table (row, task, config key by default) has one row per config, none flagged
    page.wait_for_function("() => document.querySelectorAll('#group-table tbody tr').length === 3")
    assert page.query_selector_all("#group-table tbody tr.mixed") == []
    kn = sorted(page.eval_on_selector_all("#group-table tbody td.kn", "tds => tds.map(t => t.textContent)"))
    assert kn == ["0/1", "0/5", "3/3"]
    # leave config key out: the fardp row pools both configs and is flagged
    page.uncheck('#group-by input[value="config_key"]')
    page.wait_for_function("() => document.querySelectorAll('#group-table tbody tr').length === 2")
    flagged = page.eval_on_selector_all("#group-table tbody tr.mixed", "trs => trs.map(t => t.textContent)")
    assert len(flagged) == 1 and "3/8" in flagged[0] and "mixes 2 configs" in flagged[0]
    assert "group_by=row%2Ctask" in page.url or "group_by=row,task" in page.url
    # group by τ instead: two fardp rows again
    page.check('#group-by input[value="tau"]')
    page.wait_for_function("() => document.querySelectorAll('#group-table tbody tr').length === 3")
    assert page.query_selector_all("#group-table tbody tr.mixed") == []
    assert page.js_errors == []
