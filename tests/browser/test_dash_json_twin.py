"""Issue 22: a page's JSON link opens its API twin in the browser itself (the session cookie set at sign-in),
not a 401."""
from __future__ import annotations

import json

import pytest

from lab_helpers import trial

pytestmark = pytest.mark.browser


def test_clicking_a_pages_json_link_shows_its_json(dash, page):
    dash.upload(trial(method="fardp", task="dual_button_press", channels=1, n=10))
    dash.sign_in(page, "viewer")
    page.goto(f"{dash.url}/trials?task=dual_button_press")
    page.wait_for_function("() => document.querySelectorAll('#trial-table tbody tr').length === 1")
    href = page.get_attribute("#json-twin", "href")
    assert href.startswith("/api/v1/trials?")
    with page.expect_navigation():
        page.click("#json-twin")
    body = json.loads(page.inner_text("body"))  # chromium shows a JSON answer as text
    assert body["total"] == 1 and body["items"][0]["task"] == "dual_button_press"
    # the cookie is no page script's to read (HttpOnly)
    assert "fardp_session" not in page.evaluate("document.cookie")
    assert [c["name"] for c in page.context.cookies()] == ["fardp_session"]
