"""Which Celery queue each stage of a job runs from (docs/service/deploy.md): queues name machine kinds (``cpu``, ``gpu``, a
named pool); a worker serves the queues it is started with (``fardp-lab worker --queues gpu``). A stage goes to
the queue the job names for it (``stage_queues``), else to the lab's default for that stage
(``FARDP_STAGE_QUEUES``, e.g. ``demos=cpu,eval=cpu``), else to the job's queue (``queue``, default
``FARDP_QUEUE``). The job row's ``queue`` is the queue of its next stage: the one its message goes to, and the
one a worker must serve to claim it (``backend.worker.runner``)."""
from __future__ import annotations

from backend.jobs.models import STAGE_DONE, Job


def assign(job: Job, queue: str | None, stage_queues: dict[str, str], settings) -> None:
    default = queue or settings.queue
    lab = settings.stage_queue_map
    for st in job.stages:
        st.queue = stage_queues.get(st.name) or lab.get(st.name) or default
    job.queue = next_queue(job) or default


def next_queue(job: Job) -> str | None:
    """The queue of the first stage still to run (None when every stage is done)."""
    for st in sorted(job.stages, key=lambda st: st.position):
        if st.status not in STAGE_DONE:
            return st.queue
    return None
