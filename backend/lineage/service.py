"""Lineage from what the lab stored: the job row and its stages (whose results the worker stamps with a
``provenance`` entry, ``backend.worker.provenance``) and the checkpoint rows (sha256, parent)."""
from __future__ import annotations

from sqlalchemy.orm import Session

from backend.artifacts import service as artifacts
from backend.jobs import service as jobs
from backend.jobs.models import Job
from backend.lineage.schemas import JobLineage, LineageCheckpoint, LineageDemos, LineageStage, TrialLineage
from backend.trials import service as trials

# keys of a trial's info that say where it came from (a robot trial has no job to ask)
REPORTED_KEYS = ("commit", "checkpoint", "checkpoint_sha256", "policy", "demos_hash", "demos_sha256", "tau")


def _step(meta: dict) -> int | None:
    step = (meta or {}).get("step")
    return step if isinstance(step, int) and not isinstance(step, bool) else None


def for_job(session: Session, job_id: int) -> JobLineage:
    job = jobs.get(session, job_id)
    return _job_lineage(session, job)


def _job_lineage(session: Session, job: Job) -> JobLineage:
    by_stage: dict[str, list] = {}
    for ck in artifacts.for_job(session, job.id):  # oldest first
        by_stage.setdefault(ck.stage, []).append(ck)
    stages, commits, demos = [], [], None
    for st in job.stages:
        prov = (st.result or {}).get("provenance") or {}
        commit = prov.get("commit") if isinstance(prov.get("commit"), str) else None
        if commit and commit not in commits:
            commits.append(commit)
        origin = _reused_from(st)
        rows = _checkpoints_of(session, origin, st.name) if origin is not None else by_stage.get(st.name, [])
        stages.append(LineageStage(name=st.name, status=st.status, commit=commit, reused_from_job=origin,
                                   checkpoints=[
            LineageCheckpoint(id=ck.id, sha256=ck.sha256, size_bytes=ck.size_bytes, source_path=ck.source_path,
                              parent_id=ck.parent_id, step=_step(ck.meta), final=i == len(rows) - 1,
                              created_at=ck.created_at) for i, ck in enumerate(rows)]))
        if st.name == "demos" and st.result:
            episodes = st.result.get("episodes")
            demos = LineageDemos(sha256=prov.get("demos_sha256"),
                                 episodes=episodes if isinstance(episodes, int) else None,
                                 source=st.result.get("source") if isinstance(st.result.get("source"), str) else None)
    return JobLineage(job_id=job.id, task=job.task, method=job.method, preset=job.preset,
                      overrides=list(job.overrides or []), seed=job.seed, status=job.status,
                      experiment_id=job.experiment_id, commits=commits, demos=demos, stages=stages)


def _reused_from(stage) -> int | None:
    """The job a reused stage (from_job, ``backend.jobs.reuse``) was run by."""
    if stage.status != "reused":
        return None
    job_id = ((stage.result or {}).get("reused_from") or {}).get("job_id")
    return job_id if isinstance(job_id, int) and not isinstance(job_id, bool) else None


def _checkpoints_of(session: Session, job_id: int, stage: str) -> list:
    return [ck for ck in artifacts.for_job(session, job_id) if ck.stage == stage]


def for_trial(session: Session, trial_id: int) -> TrialLineage:
    trial = trials.get(session, trial_id)
    info = trial.info or {}
    job = session.get(Job, trial.job_id) if trial.job_id is not None else None
    return TrialLineage(trial_id=trial.id, uid=trial.uid, source=trial.source, seed=trial.seed,
                        reported={k: info[k] for k in REPORTED_KEYS if k in info},
                        job=_job_lineage(session, job) if job is not None else None)
