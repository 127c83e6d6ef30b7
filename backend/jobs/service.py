"""Job lifecycle on the API side: create (validated), cancel, retry. Workers own the running
states (``backend.worker.runner``); the reaper owns ``lost`` (``backend.worker.reaper``)."""
from __future__ import annotations

from sqlalchemy import select, update
from sqlalchemy.orm import Session, selectinload

from backend.db import check_reference, utcnow
from backend.deps import after_commit
from backend.errors import AppError, get_or_404
from backend.jobs import overrides, paths, reuse, routing
from backend.jobs.dispatch import send_and_record
from backend.jobs.models import FINAL_STATES, STAGE_DONE, Job, JobStage
from backend.jobs.schemas import JobCreate
from backend.jsonsafe import first_non_finite
from backend.trials.models import Trial
from fardp import pipeline
from backend.presets import check_preset
from fardp.config import ConfigError, preset_path, to_dict
from backend.config_key import config_key
from fardp.experiment import load_experiment
from fardp.vocabulary.tasks import TASK_NAMES
from fardp.policies.registry import method_names


def resolve_config(body: JobCreate, settings) -> tuple[str, dict]:
    """The preset as stored and the resolved experiment config; a bad preset or override is a 422 naming it, with
    every override's problem at once (``backend.jobs.overrides``). The preset is checked before anything is read
    (``backend.presets``)."""
    preset = check_preset(body.preset, settings)
    try:
        problems = overrides.check(preset_path(preset), body.overrides)
        config = to_dict(load_experiment(preset, body.overrides)) if not problems else None
    except ConfigError as e:  # the preset itself (a YAML file that does not load)
        raise AppError(f"overrides: {e}", 422, "overrides") from None
    if problems:
        raise AppError(f"overrides: {'; '.join(p['msg'] for p in problems)}", 422, "overrides",
                       extra={"errors": problems})
    bad = first_non_finite(config)
    if bad:
        raise AppError(f"overrides: {bad} = {_lookup(config, bad)} is not a finite number", 422, "overrides")
    paths.check_paths(config, body.overrides, settings)  # nothing from the server's disk the lab did not put there
    return preset, config


def _lookup(tree: dict, dotted: str):
    for part in dotted.split("[")[0].split("."):
        tree = tree[part]
    return tree


def validate(session: Session, body: JobCreate, settings) -> tuple[str, dict]:
    if body.task not in TASK_NAMES:
        raise AppError(f"task: {body.task!r} is not one of {list(TASK_NAMES)}", 422, "task")
    if body.method not in method_names():
        raise AppError(f"method: {body.method!r} is not one of {method_names()}", 422, "method")
    for i, stage in enumerate(body.stages):
        if stage not in pipeline.STAGES:
            raise AppError(f"stages[{i}]: unknown stage {stage!r} (stages: {', '.join(pipeline.STAGES)})",
                           422, f"stages[{i}]")
    if len(set(body.stages)) != len(body.stages):
        raise AppError("stages: a stage appears twice", 422, "stages")
    known = [s for s in body.stages if s in pipeline.STAGE_ORDER]
    if known != sorted(known, key=pipeline.STAGE_ORDER.index):
        raise AppError(f"stages: must follow the pipeline order {' -> '.join(pipeline.STAGE_ORDER)}", 422, "stages")
    for stage in body.stage_queues:  # a queue for a stage the job does not run would be silently ignored
        if stage not in body.stages:
            raise AppError(f"stage_queues: {stage!r} is not a stage this job runs (its stages: "
                           f"{', '.join(body.stages)})", 422, f"stage_queues.{stage}")
    if unread := pipeline.unread_override(body.stages, body.overrides):  # accepted, it would be silently ignored
        raise AppError(f"overrides: {unread[1]}", 422, "overrides",
                       extra={"errors": [{"override": None, "key": unread[0], "msg": unread[1]}]})
    check_reference(session, Job.experiment_id, body.experiment_id, "experiment_id")
    return resolve_config(body, settings)


def plan_stages(session: Session, body: JobCreate) -> list[JobStage]:
    """The job's stage rows: the source job's stages it reuses (``from_job``, status "reused") and then the ones
    it runs; a list that cannot run (the eval alone with nothing to reuse) is a 422 naming what is missing."""
    src = reuse.source_job(session, body.from_job, body.task, body.method) if body.from_job is not None else None
    reused = reuse.reused_stages(body.stages, body.method, src)
    if src is not None:
        reuse.check_method(body.method, src, reused)
    reuse.check_runnable(body.stages, body.method, [st.name for st in reused], body.from_job)
    rows = [JobStage(position=i, name=st.name, status="reused", progress=1.0, result=reuse.reused_result(st))
            for i, st in enumerate(reused)]
    return rows + [JobStage(position=len(rows) + i, name=s, status="pending") for i, s in enumerate(body.stages)]


def create(session: Session, body: JobCreate, user_id: int | None, dispatcher, settings) -> Job:
    preset, config = validate(session, body, settings)
    stages = plan_stages(session, body)
    job = Job(task=body.task, method=body.method, preset=preset, overrides=body.overrides, seed=body.seed,
              experiment_id=body.experiment_id, config=config, config_key=config_key(config), status="queued", attempt=1, created_by=user_id,
              metrics={}, metrics_history=[], created_at=utcnow(), updated_at=utcnow(), from_job_id=body.from_job,
              stages=stages)
    routing.assign(job, body.queue, body.stage_queues, settings)
    session.add(job)
    session.flush()
    job_id, attempt = job.id, job.attempt
    bind = session.get_bind()
    after_commit(session, lambda: send_and_record(bind, dispatcher, job_id, attempt))  # never an uncommitted row
    return job


def get(session: Session, job_id: int) -> Job:
    return get_or_404(session, Job, job_id, "job")


def cancel(session: Session, job_id: int) -> Job:
    """A queued job is cancelled at once; a running one gets the flag its stage checks."""
    job = get(session, job_id)
    if job.status in FINAL_STATES:
        raise AppError(f"job {job_id} is already {job.status}", 409)
    if job.status == "queued":
        job.status = "cancelled"
        job.finished_at = utcnow()
        job.message = "cancelled before it started"
    job.cancel_requested = True
    job.updated_at = utcnow()
    return job


def retry(session: Session, job_id: int, dispatcher) -> Job:
    """Requeue a failed/cancelled/lost job as a new attempt; finished stages are skipped (their
    DONE.json). A queued job is sent again (its broker message may be gone, e.g. a worker killed
    after taking it from the embedded broker); the new attempt number makes stale copies no-ops."""
    job = get(session, job_id)
    if job.status not in ("queued", "failed", "cancelled", "lost"):
        raise AppError(f"job {job_id} is {job.status}; only queued, failed, cancelled or lost jobs can be retried",
                       409)
    job.status = "queued"
    job.attempt += 1
    job.cancel_requested = False
    job.error = None
    job.worker = None
    job.finished_at = None
    job.dispatched_at = None
    job.message = f"retry (attempt {job.attempt})"
    job.updated_at = utcnow()
    for st in job.stages:
        if st.status not in STAGE_DONE:
            st.status, st.progress = "pending", 0.0
    job.queue = routing.next_queue(job) or job.queue
    job_id, attempt = job.id, job.attempt
    bind = session.get_bind()
    after_commit(session, lambda: send_and_record(bind, dispatcher, job_id, attempt))
    return job


def move(session: Session, job_id: int, experiment_id: int | None) -> Job:
    """Its trials move with it, so that the experiment's results hold them. A job leaves its grid cell when it
    leaves the experiment of that grid."""
    job = get(session, job_id)
    check_reference(session, Job.experiment_id, experiment_id, "experiment_id")
    if job.experiment_id != experiment_id:
        job.grid_cell = None
    job.experiment_id = experiment_id
    job.updated_at = utcnow()
    session.execute(update(Trial).where(Trial.job_id == job_id).values(experiment_id=experiment_id))
    session.flush()
    return job


def list_stmt(status=None, task=None, method=None, experiment_id=None):
    stmt = select(Job).options(selectinload(Job.stages)).order_by(Job.id.desc())  # no N+1 over a page
    for col, val in ((Job.status, status), (Job.task, task), (Job.method, method),
                     (Job.experiment_id, experiment_id)):
        if val is not None:
            stmt = stmt.where(col == val)
    return stmt
