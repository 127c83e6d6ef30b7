"""Suite-wide fixtures.

PostgreSQL allows 100 connections. Every lab a test builds has an engine with a pool of its own (10 + 20
overflow), and a lab that is still referenced after its test (a closure, a live server's thread, a module
fixture) keeps its idle connections open: a full run on PostgreSQL ran out ("too many clients already")
about a third of the way in. After each test that made one, every PostgreSQL engine still alive gives its
idle connections back. ``Engine.dispose`` is safe for engines still in use: connections checked out finish
their work, and the next checkout opens a fresh pool.
"""
from __future__ import annotations

import gc
import os

import pytest

LAB_TEST_DIRS = ("tests/backend/", "tests/browser/", "tests/viewer/")  # the tests that build labs


@pytest.fixture(autouse=True)
def _postgres_pools_closed_after_each_test(request):
    yield
    if not os.environ.get("FARDP_TEST_POSTGRES_URL") or not request.node.nodeid.startswith(LAB_TEST_DIRS):
        return  # a walk over every live object is not free: only where a PostgreSQL lab may have been built
    try:
        from sqlalchemy.engine import Engine
    except ImportError:
        return
    for obj in gc.get_objects():
        if isinstance(obj, Engine) and obj.dialect.name == "postgresql":
            obj.dispose()
