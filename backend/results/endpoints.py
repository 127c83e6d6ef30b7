from __future__ import annotations

from datetime import datetime
from typing import Literal

from fastapi import APIRouter

from backend.deps import SessionDep, Viewer
from backend.results import service
from backend.results.schemas import ResultsSummary

router = APIRouter(prefix="/results", tags=["results"])


@router.get("/summary", response_model=ResultsSummary)
def summary(session: SessionDep, _: Viewer, experiment_id: int | None = None,
            source: Literal["sim", "real"] | None = None, since: datetime | None = None,
            until: datetime | None = None, annotated_only: bool = False, task: str | None = None,
            method: str | None = None, job_id: int | None = None):
    """``annotated_only``: only trials with at least one annotation (whose newest one counts)."""
    return service.summary(session, experiment_id=experiment_id, source=source, since=since, until=until,
                           annotated_only=annotated_only, task=task, method=method, job_id=job_id)
