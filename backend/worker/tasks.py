"""Celery tasks take ids, open their own session, and leave the state in the database."""
from __future__ import annotations

from celery.exceptions import Reject

from backend.jobs.dispatch import RUN_JOB
from backend.worker.celery_app import app


@app.task(name=RUN_JOB, acks_late=True, reject_on_worker_lost=True)
def run_job(job_id: int, attempt: int) -> str:
    from backend.settings import get_settings
    from backend.worker import stopflag
    from backend.worker.runner import run_job_attempt

    settings = get_settings()
    if stopflag.stop_requested(settings):
        # this worker is shutting down (a solo pool may still take one more message): hand it back untouched
        raise Reject("worker stopping", requeue=True)
    return run_job_attempt(settings, job_id, attempt)
