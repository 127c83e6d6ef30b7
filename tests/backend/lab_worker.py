"""A Celery worker process for the tests: the real worker, plus the stand-in test stage."""
from __future__ import annotations

import os

from fardp import pipeline
from lab_stages import DEMOS_REF, LOOP_REF, LOOP_STAGE, REF, STAGE, THREADS_REF, THREADS_STAGE

pipeline.STAGES.setdefault(STAGE, REF)
pipeline.STAGES.setdefault(LOOP_STAGE, LOOP_REF)
pipeline.STAGES.setdefault(THREADS_STAGE, THREADS_REF)
if os.environ.get("LAB_TEST_STANDIN_DEMOS"):  # a demos stage of a few bytes (tests/test_many_machines.py)
    pipeline.STAGES["demos"] = DEMOS_REF

from backend.settings import get_settings  # noqa: E402
from backend.worker.celery_app import app  # noqa: E402

if __name__ == "__main__":
    # LAB_TEST_POOL=prefork: one pool child (LAB_TEST_CONCURRENCY), as `fardp-lab worker` runs it (backend/cli.py)
    pool = ["--pool=prefork", "-c", os.environ.get("LAB_TEST_CONCURRENCY", "1")] if os.environ.get("LAB_TEST_POOL") == "prefork" else ["--pool=solo"]
    app.worker_main(["worker", *pool, "--loglevel=INFO", "-Q", ",".join(get_settings().served_queues),
                     "--without-heartbeat", "--without-gossip", "--without-mingle", "-n", f"lab-test-{os.getpid()}@%h"])
