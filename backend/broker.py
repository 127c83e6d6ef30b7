"""The Celery app's configuration, for the API (which sends jobs, ``backend.jobs.dispatch``) and the worker
(``backend.worker.celery_app``, which runs them). Settings are for long GPU jobs: a message is acknowledged
only after the job ends, a worker reserves one job at a time, a job whose worker process dies is rejected
back to the queue, Redis does not redeliver a job that is still running, and each worker child runs one job
and exits (freeing GPU memory)."""
from __future__ import annotations

from celery import Celery

from backend.settings import Settings


def transport_options(settings: Settings) -> dict:
    url = settings.resolved_broker_url
    if url.startswith("sqla+sqlite"):
        # passed to create_engine: the broker file is shared by API and workers
        return {"connect_args": {"timeout": settings.sqlite_busy_timeout_ms / 1000}}
    if url.startswith(("redis", "rediss", "sentinel")):
        return {"visibility_timeout": settings.visibility_timeout_s}
    return {}


def make_celery(settings: Settings) -> Celery:
    app = Celery("fardp_lab", broker=settings.resolved_broker_url, include=["backend.worker.tasks"])
    app.conf.update(
        task_acks_late=True,
        task_reject_on_worker_lost=True,
        worker_prefetch_multiplier=1,
        worker_max_tasks_per_child=settings.worker_max_tasks_per_child,
        task_ignore_result=True,  # the job row holds the outcome
        task_default_queue=settings.queue,
        # a job's message goes to the queue of its next stage (backend.jobs.routing, passed by the dispatcher);
        # queues are created on first use, so `fardp-lab worker --queues gpu` needs no declaration here
        task_create_missing_queues=True,
        broker_transport_options=transport_options(settings),
        broker_connection_retry_on_startup=True,
        # a send to a broker that is down fails within about a second (the job row is the outbox: the
        # reaper sends it again), instead of retrying inside the request
        broker_connection_timeout=1.0,
        task_publish_retry_policy={"max_retries": 1, "interval_start": 0, "interval_step": 0.2, "interval_max": 0.2},
        worker_hijack_root_logger=False,
        worker_send_task_events=False,
        task_serializer="json",
        accept_content=["json"],
    )
    return app


def declare_queues(url: str, names: list[str] | tuple[str, ...], attempts: int = 20, options: dict | None = None) -> None:
    """Create the broker's tables and the rows of ``names`` on a database broker (kombu's ``sqla+`` transport),
    once, before a worker's consumer or the API first uses them. That transport creates its tables, and a queue's
    row on first use, by a check then a write, guarded only by a lock inside one process: two workers started
    together on a new broker file both write, and the loser dies at start ("UNIQUE constraint failed:
    kombu_queue.name", "table kombu_queue already exists"). Here the loser retries on a fresh connection and then
    finds what the winner wrote. Other brokers declare their queues themselves."""
    import time

    from kombu import Connection
    from sqlalchemy.exc import IntegrityError, OperationalError

    if not url.startswith("sqla+"):
        return
    for attempt in range(attempts):
        try:
            with Connection(url, transport_options=options or {}) as conn:
                for name in names:
                    conn.default_channel.queue_declare(queue=name)
            return
        except (IntegrityError, OperationalError):
            if attempt == attempts - 1:
                raise
            time.sleep(0.05 * (attempt + 1))  # the other process's write lands meanwhile
