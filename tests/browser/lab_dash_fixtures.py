"""Fixtures for the dashboard and viewer tests: a live lab (uvicorn on a free port, SQLite), the viser viewer on
its own port reading the same database, and a headless Debian chromium driven by Playwright."""
from __future__ import annotations

import importlib.util
import socket

import pytest

from lab_dash import BACKEND_TESTS, CHROMIUM_ARGS, NO_CHROMIUM, chromium_path

# The service tests' database fixtures (migrated once per session, emptied per test), loaded under
# a name of their own so that this folder's conftest does not shadow theirs.
_spec = importlib.util.spec_from_file_location("backend_tests_conftest", BACKEND_TESTS / "conftest.py")
_backend_conftest = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_backend_conftest)
_databases = _backend_conftest._databases
sqlite_url = _backend_conftest.sqlite_url


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Dash:
    """A Lab (tokens per role, in-process API calls) served live, plus its viewer."""

    def __init__(self, lab, server, viewer):
        self.lab, self.server, self.viewer = lab, server, viewer
        self.url = server.url

    def upload(self, payload: dict) -> int:
        r = self.lab.post("/trials", payload)
        assert r.status_code in (200, 201), r.text
        return r.json()["trial"]["id"]

    def sign_in(self, page, role: str = "annotator") -> None:
        page.goto(f"{self.url}/login")
        page.fill("#token", self.lab.tokens[role])
        page.click("#login-form button[type=submit]")
        page.wait_for_url(f"{self.url}/results")


@pytest.fixture
def dash(sqlite_url, tmp_path):
    from lab_helpers import Lab
    from lab_server import LiveServer

    from backend.viewer.server import Viewer
    from backend.viewer.source import TrialSource
    from backend.auth.tickets import TicketChecker

    viewer_port = free_port()
    lab = Lab(sqlite_url, tmp_path, viewer_port=viewer_port, events_poll_s=0.1)
    viewer = Viewer("127.0.0.1", viewer_port, TrialSource(lab.app.state.session_factory),
                    TicketChecker(lab.settings, lab.app.state.session_factory))
    try:
        with LiveServer(lab.app) as server:
            yield Dash(lab, server, viewer)
    finally:
        viewer.stop()


_BROWSER: dict = {}


def _shared_browser():
    """One Playwright and one chromium per test process: tests/browser and tests/viewer each have a
    conftest, and a second sync Playwright in the same process would refuse to start."""
    if "browser" not in _BROWSER:
        import atexit

        from playwright.sync_api import sync_playwright

        pw = sync_playwright().start()
        _BROWSER["browser"] = pw.chromium.launch(executable_path=chromium_path(), args=CHROMIUM_ARGS)

        def close():
            _BROWSER["browser"].close()
            pw.stop()

        atexit.register(close)
    return _BROWSER["browser"]


@pytest.fixture(scope="session")
def chromium():
    if chromium_path() is None:
        pytest.skip(NO_CHROMIUM)
    return _shared_browser()


@pytest.fixture
def page(chromium):
    context = chromium.new_context(viewport={"width": 1400, "height": 1000})
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.js_errors = errors
    yield page
    context.close()
