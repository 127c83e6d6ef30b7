"""A Celery worker process for the tests: the real worker, plus the stand-in test stage."""
from __future__ import annotations

import os

from fardp import pipeline
from lab_stages import REF, STAGE

pipeline.STAGES.setdefault(STAGE, REF)

from backend.settings import get_settings  # noqa: E402
from backend.worker.celery_app import app  # noqa: E402

if __name__ == "__main__":
    app.worker_main(["worker", "--pool=solo", "--loglevel=INFO", "-Q", get_settings().queue,
                     "--without-heartbeat", "--without-gossip", "--without-mingle", "-n", f"lab-test-{os.getpid()}@%h"])
