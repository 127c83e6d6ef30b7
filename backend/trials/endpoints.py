from __future__ import annotations

from datetime import datetime, timezone
from typing import Annotated, Literal

import numpy as np
from fastapi import APIRouter, Depends, Query, Request, Response

from backend.bodies import documented, json_body
from backend.bounds import PathId, QueryId, QueryInstant
from backend.errors import AppError
from backend.auth.deps import Annotator, Viewer
from backend.deps import SessionDep, SettingsDep
from backend.pagination import Page, PageParams, page_params, paginate
from backend import export
from backend.export import ExportFormat
from backend.trials import service
from backend.trials.codec import ArrayJSONResponse, encode_array
from backend.trials.schemas import (BulkIngestResult, ChannelInfo, IngestResult, TraceOut, TrialBulkIn,
                                    TrialDetail, TrialIn, TrialOut, ViewerTicket)
from backend.auth import tickets
from fardp.records import SOURCES

TrialId = PathId
MAX_INDEX = 2**31 - 1

router = APIRouter(prefix="/trials", tags=["trials"])


@router.post("", response_model=IngestResult, status_code=201, openapi_extra=documented(TrialIn),
             responses={200: {"model": IngestResult, "description": "a trial with this uid already existed"}})
def upload(session: SessionDep, user: Annotator, body: Annotated[TrialIn, json_body(TrialIn)], response: Response):
    """Upload one trial with its traces; idempotent on ``uid``."""
    trial, created = service.ingest(session, [body], user.id, field="trial")[0]
    if not created:
        response.status_code = 200
    return IngestResult(trial=TrialOut.model_validate(trial), created=created)


@router.post("/bulk", response_model=BulkIngestResult, status_code=201, openapi_extra=documented(TrialBulkIn))
def upload_bulk(session: SessionDep, user: Annotator, body: Annotated[TrialBulkIn, json_body(TrialBulkIn)]):
    """Upload many trials in one transaction: all are stored or none."""
    results = service.ingest(session, body.trials, user.id)
    created = sum(1 for _, c in results if c)
    return BulkIngestResult(created=created, existing=len(results) - created, ids=[t.id for t, _ in results])


def trial_filters(task: str | None = None, method: str | None = None,
                  source: Literal[SOURCES] | None = None, experiment_id: QueryId = None,
                  job_id: QueryId = None, outcome: str | None = None, since: QueryInstant = None,
                  until: QueryInstant = None, annotated: bool | None = None,
                  lane: str | None = Query(None, description="pre-contact lane; 'none' = no contact reached"),
                  sort: str = Query("-id", description="id, created_at, duration_s, task, method or outcome; - descends")):
    """The trial list's filters and sort, shared by the page of trials and its export."""
    return service.list_stmt(task, method, source, experiment_id, job_id, outcome, since, until, annotated,
                             lane, sort)


TrialFilters = Annotated[object, Depends(trial_filters)]


@router.get("", response_model=Page[TrialOut])
def list_(session: SessionDep, _: Viewer, page: Annotated[PageParams, Depends(page_params)], stmt: TrialFilters):
    return paginate(session, stmt, page)


@router.get("/export", response_class=Response, responses=export.responses("the trials that match the filters"))
def export_(request: Request, session: SessionDep, user: Viewer, stmt: TrialFilters,
            format: ExportFormat = export.FORMAT_QUERY):
    """Every trial that matches the list's filters, in its sort, as CSV or JSON (at most
    ``MAX_EXPORT_ROWS``; ``info`` is a JSON string in CSV), streamed from a database cursor. The dashboard's
    download buttons link here."""
    service.check_export_size(session, stmt, export.MAX_EXPORT_ROWS)
    rows = service.export_rows(request.app.state.session_factory, stmt)
    return export.table_response(request, user.id, rows, service.EXPORT_COLUMNS, format, "trials")


@router.get("/by-uid/{uid}", response_model=TrialOut)
def get_by_uid(uid: str, session: SessionDep, _: Viewer):
    return service.get_by_uid(session, uid)


@router.get("/{trial_id}", response_model=TrialDetail)
def get(trial_id: PathId, session: SessionDep, _: Viewer):
    trial = service.get(session, trial_id)
    out = TrialOut.model_validate(trial).model_dump()
    return TrialDetail(**out, config=trial.config,
                       channels=[ChannelInfo(**c) for c in service.channels(session, trial_id)])


@router.post("/{trial_id}/viewer-ticket", response_model=ViewerTicket, status_code=201)
def viewer_ticket(trial_id: TrialId, request: Request, session: SessionDep, settings: SettingsDep, _: Viewer):
    """A short-lived ticket for the 3D viewer (its own port): the dashboard puts ``websocket_path`` in the
    viewer's ``?websocket=`` URL. The viewer checks it, and that this token is still live, before it sends
    anything of the trial."""
    service.get(session, trial_id)
    ticket, expires = tickets.issue(settings, request.state.token_id, trial_id)
    return ViewerTicket(ticket=ticket, expires_at=datetime.fromtimestamp(expires, timezone.utc),
                        websocket_path=f"/trial/{trial_id}?ticket={ticket}")


@router.get("/{trial_id}/traces", response_model=dict[str, TraceOut])
def read_traces(trial_id: TrialId, session: SessionDep, settings: SettingsDep, _: Viewer,
                channels: str = Query(..., max_length=10_000, description="comma-separated channel names (at most "
                                      "100; a name given twice is read once)"),
                points: int = Query(1000, ge=2, le=200_000), raw: bool = False):
    """Several channels of one trial in one call (a dashboard plot), each downsampled alike. A raw read
    returns at most ``FARDP_MAX_RAW_POINTS`` samples over all its channels; page single channels beyond that."""
    names = list(dict.fromkeys(c for c in channels.split(",") if c))[:100]
    if raw:
        total = sum(service.channel_length(session, trial_id, c) or 0 for c in names)
        if total > settings.max_raw_points:
            raise AppError(f"raw: these channels hold {total} samples, more than the {settings.max_raw_points} a raw "
                           f"read returns at once; read them one by one with offset= and limit=, or use points=",
                           422, "raw")
    out = {}
    for channel in names:
        t, v, n = service.read_channel(session, trial_id, channel, None if raw else points)
        out[channel] = dict(channel=channel, n=n, downsampled=len(v) < n, t=t, values=v, encoding="json",
                            offset=0, next_offset=None)
    return ArrayJSONResponse(out)


BINARY = {"application/octet-stream": {"schema": {"type": "string", "format": "binary"}}}


@router.get("/{trial_id}/traces/{channel:path}", response_model=TraceOut,
            responses={200: {"content": BINARY, "description": "encoding=binary: the page's k times then its k "
                             "values, little-endian float64 (headers X-Trace-Samples, X-Trace-Total, "
                             "X-Trace-Offset, X-Trace-Next-Offset)"}})
def read_trace(trial_id: TrialId, channel: str, session: SessionDep, settings: SettingsDep, _: Viewer,
               points: int = Query(1000, ge=2, le=200_000, description="at most this many points (min/max kept)"),
               raw: bool = Query(False, description="stored samples, no downsampling (paged: offset, limit)"),
               offset: int = Query(0, ge=0, le=MAX_INDEX, description="raw reads: the first sample"),
               limit: int | None = Query(None, ge=1, le=MAX_INDEX, description="raw reads: at most this many "
                                         "samples (≤ FARDP_MAX_RAW_POINTS); without it the whole channel must fit"),
               encoding: Literal["json", "base64", "binary"] = "json"):
    cap = settings.max_raw_points
    if raw:
        if limit is None:
            n = service.channel_length(session, trial_id, channel)
            if n is not None and n - min(offset, n) > cap:
                raise AppError(f"raw: channel {channel!r} holds {n} samples, more than the {cap} a raw read returns "
                               f"at once; page it with offset= and limit= (limit ≤ {cap}), use encoding=binary for "
                               f"the most compact pages, or ask for points=", 422, "raw")
            limit = cap
        elif limit > cap:
            raise AppError(f"limit: at most {cap} samples per raw read", 422, "limit")
        t, v, n = service.read_raw(session, trial_id, channel, offset, limit)
        start = min(offset, n)
    else:
        t, v, n = service.read_channel(session, trial_id, channel, points)
        start = 0
    next_offset = start + len(v) if raw and start + len(v) < n else None
    if encoding == "binary":
        headers = {"X-Trace-Samples": str(len(v)), "X-Trace-Total": str(n), "X-Trace-Offset": str(start),
                   "X-Trace-Next-Offset": "" if next_offset is None else str(next_offset)}
        return Response(np.ascontiguousarray(t, "<f8").tobytes() + np.ascontiguousarray(v, "<f8").tobytes(),
                        media_type="application/octet-stream", headers=headers)
    common = dict(channel=channel, n=n, downsampled=len(v) < n and not raw, offset=start, next_offset=next_offset)
    if encoding == "base64":
        body = dict(**common, t=encode_array(t), values=encode_array(v), encoding="base64-f8")
    else:
        body = dict(**common, t=t, values=v, encoding="json")
    return ArrayJSONResponse(body)  # already plain data: skip a second validation pass over the arrays
