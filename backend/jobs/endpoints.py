from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Depends, Request

from backend.bounds import PathId, QueryId
from backend.artifacts import service as artifacts
from backend.artifacts.schemas import CheckpointOut
from backend.auth.deps import Annotator, Viewer
from backend.deps import SessionDep, SettingsDep
from backend.jobs import service
from backend.jobs.redact import for_reader
from backend.jobs.schemas import JobCreate, JobDetail, JobMove, JobOut
from backend.jobs import presence
from backend.pagination import Page, PageParams, page_params, paginate

router = APIRouter(prefix="/jobs", tags=["jobs"])
Status = Literal["queued", "running", "succeeded", "failed", "cancelled", "lost"]


@router.post("", response_model=JobDetail, status_code=201)
def create(body: JobCreate, request: Request, session: SessionDep, user: Annotator):
    job = service.create(session, body, user.id, request.app.state.dispatcher, request.app.state.settings)
    return for_reader(job, user, JobDetail)


@router.get("", response_model=Page[JobOut])
def list_(session: SessionDep, settings: SettingsDep, user: Viewer, page: Annotated[PageParams, Depends(page_params)],
          status: Status | None = None, task: str | None = None, method: str | None = None,
          experiment_id: QueryId = None):
    """Failures read in full by admins; others read each failure's last line, with server paths as <path>."""
    out = paginate(session, service.list_stmt(status, task, method, experiment_id), page)
    presence.mark_served(session, out.items, settings)
    out.items = [for_reader(job, user, JobOut) for job in out.items]
    return out


@router.get("/{job_id}", response_model=JobDetail)
def get(job_id: PathId, session: SessionDep, settings: SettingsDep, user: Viewer):
    """``error`` (the traceback) and ``log_tail`` in full for admins; for other roles ``error`` is the failure's
    last line and every absolute server path in ``message``, ``error`` and ``log_tail`` reads ``<path>``."""
    return for_reader(presence.mark_served(session, [service.get(session, job_id)], settings)[0], user, JobDetail)


@router.post("/{job_id}/cancel", response_model=JobDetail)
def cancel(job_id: PathId, session: SessionDep, user: Annotator):
    return for_reader(service.cancel(session, job_id), user, JobDetail)


@router.post("/{job_id}/retry", response_model=JobDetail)
def retry(job_id: PathId, request: Request, session: SessionDep, user: Annotator):
    return for_reader(service.retry(session, job_id, request.app.state.dispatcher), user, JobDetail)


@router.post("/{job_id}/move", response_model=JobDetail)
def move(job_id: PathId, body: JobMove, session: SessionDep, user: Annotator):
    """Move a job, and the trials it stored, into an experiment (or out of any, with null)."""
    return for_reader(service.move(session, job_id, body.experiment_id), user, JobDetail)


@router.get("/{job_id}/checkpoints", response_model=list[CheckpointOut])
def checkpoints(job_id: PathId, session: SessionDep, _: Viewer):
    service.get(session, job_id)
    return artifacts.for_job(session, job_id)
