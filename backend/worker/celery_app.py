"""The worker's Celery app (``celery -A backend.worker.celery_app worker``): the configuration of
``backend.broker`` and the worker's start and shutdown hooks."""
from __future__ import annotations

from celery import signals

from backend.broker import declare_queues, make_celery, transport_options
from backend.settings import get_settings
from fardp import threads

# Before anything loads torch: its OpenMP threads wait passively (fardp.threads), also in the pool's children.
threads.set_wait_policy()
app = make_celery(get_settings())


@signals.worker_init.connect
def _fresh_start(sender=None, **_):
    from backend.worker import stopflag

    settings = get_settings()
    stopflag.clear(settings)  # a flag left by an earlier process with our pid
    # two workers started together on a new embedded broker would race to create its queues (backend.broker)
    declare_queues(settings.resolved_broker_url, settings.served_queues, options=transport_options(settings))
    # the pool's processes (forked after this) share the cores: each job's stages get their share of threads
    threads.configure_process(concurrency=getattr(sender, "concurrency", None))


_presence = []


@signals.worker_ready.connect
def _announce(**_):
    """Beat into the workers table with the queues this worker serves (``backend.worker.presence``)."""
    from backend.worker.presence import Presence

    _presence.append(Presence(get_settings()).start())


@signals.worker_shutdown.connect
def _withdraw(**_):
    while _presence:
        _presence.pop().stop()


@signals.worker_shutting_down.connect
def _stop_running_stage(**_):
    """Warm shutdown: tell the running job (``backend.worker.stopflag``) to stop its stage and requeue."""
    from backend.worker import stopflag

    stopflag.request_stop(get_settings())
