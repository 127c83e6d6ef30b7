"""Jobs that build on earlier jobs (``from_job``): which of the source job's finished stages a new job reuses,
and whether a stage list can run at all.

A stage needs the outputs of every earlier pipeline stage that applies to the method (Stage 1 its demos, the eval
its Stage 1..3 checkpoints); a job either runs those itself or reuses them from its source. What is reused is
the stages before the first one the job names, taken from the source's run folder read-only: the worker links
their files into the new job's own folder (``backend.worker.reuse``), so the pipeline finds them (their
``DONE.json`` and checkpoints) where it always looks, and nothing is ever written into the source.
"""
from __future__ import annotations

from sqlalchemy.orm import Session

from backend.errors import AppError
from backend.jobs.models import FINAL_STATES, STAGE_DONE, Job
from fardp import pipeline


def applies(stage: str, method: str) -> bool:
    """Whether ``stage`` produces something for ``method`` (Stage 2 of a baseline does not)."""
    return stage not in pipeline.TRAINING_STAGES or pipeline.stage_ref(stage, method) is not None


def needs(stage: str, method: str) -> list[str]:
    """The earlier pipeline stages whose outputs ``stage`` reads (none for a stage that does not apply)."""
    if stage not in pipeline.STAGE_ORDER or not applies(stage, method):
        return []
    return [s for s in pipeline.STAGE_ORDER[:pipeline.STAGE_ORDER.index(stage)] if applies(s, method)]


# the stages a job of another method may reuse from a source job: demos are every method's (a task's demo set
# serves all its rows); a method evaluated from another's run (HF alone, HF-distilled alone: FA-RDP's) reuses all
# of it; one whose Stage 1 is another's network (Consistency: FA-RDP's) reuses up to that Stage 1
SHARED_BY_EVERY_METHOD = ("demos",)


def reusable_from(method: str, source_method: str) -> tuple[str, ...]:
    """The pipeline stages a ``method`` job may reuse from a finished ``source_method`` job."""
    from fardp.policies.registry import METHODS

    if method == source_method:
        return pipeline.STAGE_ORDER
    spec = METHODS.get(method)
    if spec is not None and spec.evaluates_run_of == source_method:
        return pipeline.STAGE_ORDER
    if spec is not None and spec.stage1_of == source_method:
        return ("demos", "stage1")
    return SHARED_BY_EVERY_METHOD


def source_job(session: Session, from_job: int, task: str, method: str) -> Job:
    """The job named by ``from_job``, refused (a 422 naming ``from_job``) unless it is finished and of the same
    task: its checkpoints were trained on that task. A source of another method is checked against the stages
    reused from it (:func:`check_method`)."""
    src = session.get(Job, from_job)
    if src is None:
        raise AppError(f"from_job: there is no job {from_job}", 422, "from_job")
    if src.status not in FINAL_STATES:
        raise AppError(f"from_job: job {from_job} is {src.status}; only a finished job's run folder can be reused",
                       422, "from_job")
    for what, mine, theirs in (("task", task, src.task),):
        if mine != theirs:
            raise AppError(f"from_job: job {from_job} ran {what} {theirs!r}, not {mine!r}; its stages cannot be "
                           f"reused by a {mine!r} job", 422, "from_job")
    if not src.workdir:
        raise AppError(f"from_job: job {from_job} has no run folder", 422, "from_job")
    return src


def reused_stages(stages: list[str], method: str, src: Job | None) -> list:
    """The source's finished stage rows this job reuses: those before the first stage it runs (a later one would
    not match what it runs anew) that apply to its method (a distillation reuses no Stage 2)."""
    if src is None:
        return []
    known = [s for s in stages if s in pipeline.STAGE_ORDER]
    first = pipeline.STAGE_ORDER.index(known[0]) if known else len(pipeline.STAGE_ORDER)
    earlier = set(pipeline.STAGE_ORDER[:first])
    return [st for st in src.stages if st.name in earlier and st.status in STAGE_DONE
            and (src.method == method or applies(st.name, method))]


def check_method(method: str, src: Job, reused: list) -> None:
    """Refuse (422) reusing from a job of another method anything but what :func:`reusable_from` allows: its
    checkpoints were trained for another policy."""
    allowed = reusable_from(method, src.method)
    wrong = [st.name for st in reused if st.name not in allowed]
    if wrong:
        raise AppError(f"from_job: job {src.id} ran method {src.method!r}, not {method!r}; its stages cannot be "
                       f"reused by a {method!r} job ({', '.join(wrong)}: only {', '.join(allowed)} can be)", 422,
                       "from_job")


def check_runnable(stages: list[str], method: str, reused: list[str], from_job: int | None) -> None:
    """Refuse (422) a stage list that would fail at run time for want of an earlier stage's outputs, naming them."""
    have = set(stages) | set(reused)
    for stage in stages:
        missing = [s for s in needs(stage, method) if s not in have]
        if not missing:
            continue
        names = ", ".join(missing)
        if from_job is None:
            raise AppError(f"stages: {stage} needs the outputs of {names}, which this job does not run; add "
                           f"{'it' if len(missing) == 1 else 'them'} to stages, or set from_job to a finished job "
                           f"that ran {'it' if len(missing) == 1 else 'them'}", 422, "stages",
                           extra={"missing": missing})
        raise AppError(f"from_job: job {from_job} has no finished {names}, which {stage} needs; add "
                       f"{'it' if len(missing) == 1 else 'them'} to stages or pick another source job", 422,
                       "from_job", extra={"missing": missing})


def reused_result(st) -> dict:
    """A reused stage's result: the source's (its provenance, demos hash...) and where it came from, the first
    job that ran it when the source had reused it too (whose checkpoints the lineage shows)."""
    result = dict(st.result or {})
    origin = result.get("reused_from") or {"job_id": st.job_id, "stage": st.name}
    return {**result, "reused_from": origin}
