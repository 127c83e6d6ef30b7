from __future__ import annotations

from datetime import datetime
from typing import Annotated, Literal

from fastapi import APIRouter, Query

from backend.bounds import QueryId, QueryInstant
from backend.deps import SessionDep, Viewer
from backend.results import service
from backend.results.schemas import ResultsSummary
from backend.results.tables import build_tables
from fardp.eval.records import SOURCES

router = APIRouter(prefix="/results", tags=["results"])
Verdict = Annotated[Literal["annotated", "judged"], Query(
    description="annotated (default): the newest annotation counts; judged: the simulator's or the robot "
                "runtime's own verdict, as the run reported it")]


@router.get("/summary", response_model=ResultsSummary)
def summary(session: SessionDep, _: Viewer, experiment_id: QueryId = None,
            source: Literal[SOURCES] | None = None, since: QueryInstant = None,
            until: QueryInstant = None, annotated_only: bool = False, task: str | None = None,
            method: str | None = None, job_id: QueryId = None, verdict: Verdict = "annotated"):
    """``annotated_only``: only trials with at least one annotation (whose newest one counts)."""
    return service.summary(session, experiment_id=experiment_id, source=source, since=since, until=until,
                           annotated_only=annotated_only, task=task, method=method, job_id=job_id, verdict=verdict)


@router.get("/tables")
def tables(session: SessionDep, _: Viewer, source: Literal[SOURCES] = "sim",
           experiment_id: QueryId = None, annotated_only: bool = False, job_id: QueryId = None,
           verdict: Verdict = "annotated"):
    """The paper's Tables I-III and the pre-contact lane counts (Fig. 8) for one source: sim and
    real trials are never pooled, so ``source`` always has a value (default ``sim``)."""
    s = service.summary(session, experiment_id=experiment_id, source=source, annotated_only=annotated_only,
                        job_id=job_id, verdict=verdict)
    return {"source": source, "experiment_id": experiment_id, "verdict": verdict, "trials": s.trials,
            **build_tables(s.rates)}
