"""Hands a job to Celery. The message carries only ``(job_id, attempt)``; the row says the rest."""
from __future__ import annotations

import logging
from functools import cached_property

from backend.settings import Settings

log = logging.getLogger(__name__)
RUN_JOB = "fardp_lab.run_job"


class Dispatcher:
    def __init__(self, settings: Settings):
        self.settings = settings

    @cached_property
    def celery(self):
        from backend.worker.celery_app import make_celery

        return make_celery(self.settings)

    def send(self, job_id: int, attempt: int) -> None:
        try:
            self.celery.send_task(RUN_JOB, args=[job_id, attempt])
        except Exception:  # the row stays queued; retry re-sends it
            log.exception("could not enqueue job %s (attempt %s)", job_id, attempt)


class NullDispatcher:
    """For API tests without a broker: remembers what would have been sent."""

    def __init__(self):
        self.sent: list[tuple[int, int]] = []

    def send(self, job_id: int, attempt: int) -> None:
        self.sent.append((job_id, attempt))
