from __future__ import annotations

from datetime import datetime
from typing import Annotated, Literal

from fastapi import APIRouter, Query, Request
from fastapi.responses import Response

from backend.bounds import QueryId, QueryInstant
from backend.auth.deps import Viewer
from backend.deps import SessionDep
from backend.results import service
from backend.results.schemas import ResultGroups, ResultsSummary
from backend import export
from backend.export import ExportFormat
from backend.results.tables import TABLE_EXPORT_COLUMNS, build_tables, table_rows
from fardp.records import SOURCES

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


def _tables(session, source, experiment_id, annotated_only, job_id, verdict="annotated") -> dict:
    s = service.summary(session, experiment_id=experiment_id, source=source, annotated_only=annotated_only,
                        job_id=job_id, verdict=verdict)
    return {"source": source, "experiment_id": experiment_id, "verdict": verdict, "trials": s.trials,
            "aborted": sum(r.aborted for r in s.rates), **build_tables(s.rates)}


@router.get("/tables")
def tables(session: SessionDep, _: Viewer, source: Literal[SOURCES] = "sim",
           experiment_id: QueryId = None, annotated_only: bool = False, job_id: QueryId = None,
           verdict: Verdict = "annotated"):
    """The paper's Tables I-III and the pre-contact lane counts (Fig. 8) for one source: sim and
    real trials are never pooled, so ``source`` always has a value (default ``sim``)."""
    return _tables(session, source, experiment_id, annotated_only, job_id, verdict)


@router.get("/tables/export", response_class=Response,
            responses=export.responses("one row per table, method and task (task avg: the row's Avg.)"))
def tables_export(request: Request, session: SessionDep, user: Viewer, source: Literal[SOURCES] = "sim",
                  experiment_id: QueryId = None, annotated_only: bool = False, job_id: QueryId = None,
                  format: ExportFormat = export.FORMAT_QUERY, verdict: Verdict = "annotated"):
    """The tables of ``GET /results/tables`` (same filters) as CSV or JSON: k, n, rate and the Wilson 95%
    interval of every cell; the task ``avg`` row holds the Avg. column (mean of the task rates) with the pooled
    k/n and its interval."""
    built = _tables(session, source, experiment_id, annotated_only, job_id, verdict)
    name = f"results-{source}" + ("-judged" if verdict == "judged" else "")
    return export.table_response(request, user.id, table_rows(built, source), TABLE_EXPORT_COLUMNS, format, name)


@router.get("/verdicts")
def claim_verdicts(session: SessionDep, _: Viewer, source: Literal[SOURCES] = "sim", experiment_id: QueryId = None,
                   job_id: QueryId = None, train_seed: int | None = Query(None, ge=-2**63, lt=2**63),
                   verdict: Verdict = "annotated"):
    """The verdict of each claim of the paper (supported / contradicted / undecided with the n that would decide
    it / no data) on the filtered trials, per row (a variant is its own row): CMH over tasks, exact McNemar per
    task on the seeds both rows ran, by the project's one statistics module (``fardp.eval.verdicts``). ``text``
    is the report docs/results.md's generated block holds. ``replicates``: cells that pool several trained
    networks (pass ``train_seed`` to take one)."""
    from backend.results import verdicts

    return {"source": source, "experiment_id": experiment_id, "verdict": verdict,
            **verdicts.report(session, source=source, experiment_id=experiment_id, job_id=job_id,
                              train_seed=train_seed, verdict=verdict)}


GROUP_BY_QUERY = Query("row,task,config_key", max_length=200,
                       description="comma-separated, any of: " + ", ".join(service.GROUP_KEYS))


def _grouped(session, group_by, source, experiment_id, annotated_only, job_id, task, method, verdict):
    return service.grouped(session, service.parse_group_by(group_by), source=source, experiment_id=experiment_id,
                           annotated_only=annotated_only, job_id=job_id, task=task, method=method, verdict=verdict)


@router.get("/groups", response_model=ResultGroups)
def groups(session: SessionDep, _: Viewer, group_by: str = GROUP_BY_QUERY,
           source: Literal[SOURCES] | None = None, experiment_id: QueryId = None, annotated_only: bool = False,
           job_id: QueryId = None, task: str | None = None, method: str | None = None,
           verdict: Verdict = "annotated"):
    """Success k/n (Wilson 95%) per combination of the chosen keys (row, method, task, experiment, config_key,
    train_seed, source, tau). Each row lists the config keys and training seeds it pools, and ``mixed_configs`` /
    ``mixed_train_seeds`` are true when there are several: a result over trials of different configs or of
    different trained networks is flagged, never pooled silently. A variant row (``fardp_eq3``) is its own
    ``row``; grouped by ``method`` it pools with its base method, flagged by its config keys."""
    return _grouped(session, group_by, source, experiment_id, annotated_only, job_id, task, method, verdict)


GROUP_COLUMNS = ("k", "n", "rate", "ci_low", "ci_high", "aborted", "mixed_configs", "config_keys", "mixed_train_seeds",
                 "train_seeds")


@router.get("/groups/export", response_class=Response, responses=export.responses("the rows of GET /results/groups"))
def groups_export(request: Request, session: SessionDep, user: Viewer, group_by: str = GROUP_BY_QUERY,
                  source: Literal[SOURCES] | None = None, experiment_id: QueryId = None,
                  annotated_only: bool = False, job_id: QueryId = None, task: str | None = None,
                  method: str | None = None, format: ExportFormat = export.FORMAT_QUERY,
                  verdict: Verdict = "annotated"):
    """``GET /results/groups`` (same parameters) as CSV or JSON, the grouping columns first."""
    result = _grouped(session, group_by, source, experiment_id, annotated_only, job_id, task, method, verdict)
    rows = [{**r.group, **r.model_dump(exclude={"group"})} for r in result.rows]
    return export.table_response(request, user.id, rows, [*result.group_by, *GROUP_COLUMNS], format, "results-groups")
