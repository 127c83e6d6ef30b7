from __future__ import annotations

from fastapi import APIRouter, Query

from backend.compare import service
from backend.compare.schemas import CompareOut
from backend.deps import SessionDep, Viewer

router = APIRouter(tags=["compare"])
IDS = r"^[0-9,]*$"


@router.get("/compare", response_model=CompareOut)
def compare(session: SessionDep, _: Viewer,
            jobs: str = Query("", max_length=200, pattern=IDS, description="comma-separated job ids, e.g. 3,7"),
            experiments: str = Query("", max_length=200, pattern=IDS, description="comma-separated experiment ids")):
    """The data of the dashboard's /compare page (its JSON twin): two or more jobs and experiments side by side."""
    return service.compare(session, service.parse_ids(jobs, "jobs"), service.parse_ids(experiments, "experiments"))
