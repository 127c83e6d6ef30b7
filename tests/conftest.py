"""Suite-wide fixtures.

PostgreSQL allows 100 connections. Every lab a test builds has an engine with a pool of its own (10 + 20
overflow), and a lab that is still referenced after its test (a closure, a live server's thread, a module
fixture) keeps its idle connections open: a full run on PostgreSQL ran out ("too many clients already")
about a third of the way in. After each test that made one, every PostgreSQL engine still alive gives its
idle connections back. ``Engine.dispose`` is safe for engines still in use: connections checked out finish
their work, and the next checkout opens a fresh pool.

The engines are found through a weak set that every engine joins when it first connects (an engine that
never connected holds no connection), not by walking ``gc.get_objects()``: that walk cost about 0.2 s of CPU
after each lab test (tests/backend/test_lab_api.py on SQLite and PostgreSQL: 43 s -> 26 s of CPU), more as the
heap of a full run grows.
"""
from __future__ import annotations

import os
import weakref

import pytest

LAB_TEST_DIRS = ("tests/backend/", "tests/browser/", "tests/viewer/")  # the tests that build labs

try:
    from sqlalchemy import event
    from sqlalchemy.engine import Engine
except ImportError:  # pragma: no cover - the lab's dependencies are not installed
    Engine = None

_connected_engines: weakref.WeakSet = weakref.WeakSet()
if Engine is not None:
    # a class-level listener: it fires for every engine, made before or after this line, in any thread. An
    # engine with other execution options shares the pool of the engine it was made from: that one is kept.
    event.listen(Engine, "engine_connect",
                 lambda conn: _connected_engines.add(getattr(conn.engine, "_proxied", conn.engine)))


@pytest.fixture(autouse=True)
def _postgres_pools_closed_after_each_test(request):
    yield
    if not os.environ.get("FARDP_TEST_POSTGRES_URL") or not request.node.nodeid.startswith(LAB_TEST_DIRS):
        return
    for engine in list(_connected_engines):
        if engine.dialect.name == "postgresql":
            engine.dispose()
