"""Issue 22: the API docs work offline. Swagger UI's assets come from a Python package, the spec declares
the bearer scheme (an Authorize button), and ``/docs`` leads there."""
from __future__ import annotations

from urllib.parse import urlparse

import pytest

pytestmark = pytest.mark.browser

LOCAL_HOSTS = ("127.0.0.1", "localhost")


def test_swagger_renders_with_all_outside_network_blocked(dash, page):
    blocked: list[str] = []

    def only_local(route):
        if urlparse(route.request.url).hostname in LOCAL_HOSTS:
            route.continue_()
        else:
            blocked.append(route.request.url)
            route.abort()

    page.route("**/*", only_local)
    page.goto(f"{dash.url}/docs")  # the short address redirects to the API's docs
    assert urlparse(page.url).path == "/api/v1/docs"
    page.wait_for_selector(".opblock-summary-path", timeout=15_000)
    paths = page.eval_on_selector_all(".opblock-summary-path", "els => els.map(e => e.textContent.trim())")
    spec = dash.lab.client.get("/api/v1/openapi.json").json()
    assert set(paths) == set(spec["paths"])  # every operation rendered, from the local spec
    assert page.is_visible("button.authorize")  # the bearer scheme is declared
    assert blocked == []  # nothing was even asked of the outside
    assert page.js_errors == []
