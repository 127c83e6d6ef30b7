"""Celery tasks take ids, open their own session, and leave the state in the database."""
from __future__ import annotations

from backend.jobs.dispatch import RUN_JOB
from backend.worker.celery_app import app


@app.task(name=RUN_JOB, acks_late=True, reject_on_worker_lost=True)
def run_job(job_id: int, attempt: int) -> str:
    from backend.settings import get_settings
    from backend.worker import stopflag
    from backend.worker.runner import leave_to_outbox, run_job_attempt

    settings = get_settings()
    if stopflag.stop_requested(settings):
        # This worker is shutting down, yet its consumer still takes messages while the pool drains: the job it
        # has just requeued comes straight back. A Reject(requeue=True) would hand it back to this worker in a
        # loop, a new pool child each time, until Celery SIGKILLs one (measured: the worker took 10.7 s to exit,
        # 3-6 s without). Instead, ack it and leave the job to the outbox: the row stays queued, marked unsent,
        # and the API's outbox pass sends it again, to another worker or this one's successor.
        leave_to_outbox(settings, job_id, attempt)
        return "left to the outbox"
    return run_job_attempt(settings, job_id, attempt)
