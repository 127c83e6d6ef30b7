from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Query, Request

from backend.compare import service
from backend.compare.schemas import CompareOut
from backend.auth.deps import Viewer
from backend.deps import SessionDep
from backend import export
from backend.export import ExportFormat

router = APIRouter(tags=["compare"])
IDS = r"^[0-9,]*$"


@router.get("/compare", response_model=CompareOut)
def compare(session: SessionDep, _: Viewer,
            jobs: str = Query("", max_length=200, pattern=IDS, description="comma-separated job ids, e.g. 3,7"),
            experiments: str = Query("", max_length=200, pattern=IDS, description="comma-separated experiment ids")):
    """The data of the dashboard's /compare page (its JSON twin): two or more jobs and experiments side by side."""
    return service.compare(session, service.parse_ids(jobs, "jobs"), service.parse_ids(experiments, "experiments"))


@router.get("/compare/export", response_class=export.Response, responses=export.responses("one table of a comparison"))
def compare_export(request: Request, session: SessionDep, user: Viewer,
                   jobs: str = Query("", max_length=200, pattern=IDS, description="comma-separated job ids"),
                   experiments: str = Query("", max_length=200, pattern=IDS, description="comma-separated experiment ids"),
                   table: Literal[service.COMPARE_TABLES] = Query("success", description="success, tests or config"),
                   format: ExportFormat = export.FORMAT_QUERY):
    """A table of the compare view as CSV or JSON: success (k/n and Wilson interval per task and group), tests
    (Fisher's and McNemar's per pair of groups) or config (the keys whose values differ, one column per side)."""
    out = service.compare(session, service.parse_ids(jobs, "jobs"), service.parse_ids(experiments, "experiments"))
    rows, columns = service.export_rows(out, table)
    return export.table_response(request, user.id, rows, columns, format, f"compare-{table}")
