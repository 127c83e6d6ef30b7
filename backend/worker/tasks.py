"""Celery tasks take ids, open their own session, and leave the state in the database."""
from __future__ import annotations

from backend.jobs.dispatch import RUN_JOB
from backend.worker.celery_app import app


@app.task(name=RUN_JOB, acks_late=True, reject_on_worker_lost=True)
def run_job(job_id: int, attempt: int) -> str:
    from backend.settings import get_settings
    from backend.worker.runner import run_job_attempt

    return run_job_attempt(get_settings(), job_id, attempt)
