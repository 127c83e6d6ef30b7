"""Workers started together on a new embedded broker: kombu's SQLAlchemy transport creates its tables and each
queue's row by a check and then a write, locked only within one process, so of two workers started at the same
moment one died at start ("UNIQUE constraint failed: kombu_queue.name", "table kombu_queue already exists"; seen
with `fardp-lab worker` twice in a row, and in 4 of 6 rounds of three processes here). ``declare_queues`` (run by
``prepare`` and by every worker before its consumer starts) retries the loser, which then finds the rows."""
from __future__ import annotations

import multiprocessing as mp
import sqlite3

from backend.broker import declare_queues

QUEUES = ["fardp", "cpu"]


def _declare(url: str, barrier, results) -> None:
    barrier.wait()  # all at once, as two `fardp-lab worker` started by one shell line
    try:
        declare_queues(url, QUEUES)
        results.put("ok")
    except Exception as e:  # noqa: BLE001 - the test reports what killed the process
        results.put(f"{type(e).__name__}: {str(e)[:120]}")


def test_workers_started_at_the_same_moment_on_a_new_broker_all_declare_their_queues(tmp_path):
    ctx = mp.get_context("fork")  # the parent has opened no broker connection
    for round_ in range(5):
        path = tmp_path / f"broker-{round_}.sqlite"
        barrier, results = ctx.Barrier(3), ctx.Queue()
        procs = [ctx.Process(target=_declare, args=(f"sqla+sqlite:///{path}", barrier, results)) for _ in range(3)]
        for p in procs:
            p.start()
        for p in procs:
            p.join(60)
        assert [results.get(timeout=5) for _ in procs] == ["ok"] * 3, f"round {round_}"
        with sqlite3.connect(path) as c:
            assert sorted(n for (n,) in c.execute("select name from kombu_queue")) == sorted(QUEUES)


def test_a_new_lab_declares_its_queues_before_any_worker_starts(tmp_path, monkeypatch):
    from backend.cli import prepare
    from backend.settings import Settings

    monkeypatch.delenv("FARDP_BROKER_URL", raising=False)
    settings = Settings(data_dir=tmp_path / "lab")
    prepare(settings)
    with sqlite3.connect(settings.resolved_broker_url[len("sqla+sqlite:///"):]) as c:
        assert set(settings.served_queues) <= {n for (n,) in c.execute("select name from kombu_queue")}
