from __future__ import annotations

from datetime import datetime, timezone
from typing import Annotated, Literal

from fastapi import APIRouter, Depends, Query, Request, Response

from backend.auth import service as auth_service
from backend.deps import Annotator, SessionDep, SettingsDep, Viewer, token_from
from backend.pagination import Page, PageParams, page_params, paginate
from backend.trials import service
from backend.trials.codec import ArrayJSONResponse, encode_array
from backend.trials.schemas import (BulkIngestResult, ChannelInfo, IngestResult, TraceOut, TrialBulkIn,
                                    TrialDetail, TrialIn, TrialOut, ViewerTicket)
from backend.viewer import tickets

TrialId = int

router = APIRouter(prefix="/trials", tags=["trials"])


@router.post("", response_model=IngestResult, status_code=201,
             responses={200: {"model": IngestResult, "description": "a trial with this uid already existed"}})
def upload(body: TrialIn, session: SessionDep, user: Annotator, response: Response):
    """Upload one trial with its traces; idempotent on ``uid``."""
    trial, created = service.ingest(session, [body], user.id, field="trial")[0]
    if not created:
        response.status_code = 200
    return IngestResult(trial=TrialOut.model_validate(trial), created=created)


@router.post("/bulk", response_model=BulkIngestResult, status_code=201)
def upload_bulk(body: TrialBulkIn, session: SessionDep, user: Annotator):
    """Upload many trials in one transaction: all are stored or none."""
    results = service.ingest(session, body.trials, user.id)
    created = sum(1 for _, c in results if c)
    return BulkIngestResult(created=created, existing=len(results) - created, ids=[t.id for t, _ in results])


@router.get("", response_model=Page[TrialOut])
def list_(session: SessionDep, _: Viewer, page: Annotated[PageParams, Depends(page_params)],
          task: str | None = None, method: str | None = None,
          source: Literal["sim", "real"] | None = None, experiment_id: int | None = None,
          job_id: int | None = None, outcome: str | None = None, since: datetime | None = None,
          until: datetime | None = None, annotated: bool | None = None,
          lane: str | None = Query(None, description="pre-contact lane; 'none' = no contact reached"),
          sort: str = Query("-id", description="id, created_at, duration_s, task, method or outcome; - descends")):
    stmt = service.list_stmt(task, method, source, experiment_id, job_id, outcome, since, until, annotated,
                             lane, sort)
    return paginate(session, stmt, page)


@router.get("/by-uid/{uid}", response_model=TrialOut)
def get_by_uid(uid: str, session: SessionDep, _: Viewer):
    return service.get_by_uid(session, uid)


@router.get("/{trial_id}", response_model=TrialDetail)
def get(trial_id: int, session: SessionDep, _: Viewer):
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
    row = auth_service.token_row(session, token_from(request))
    ticket, expires = tickets.issue(settings, row.id, trial_id)
    return ViewerTicket(ticket=ticket, expires_at=datetime.fromtimestamp(expires, timezone.utc),
                        websocket_path=f"/trial/{trial_id}?ticket={ticket}")


@router.get("/{trial_id}/traces", response_model=dict[str, TraceOut])
def read_traces(trial_id: int, session: SessionDep, _: Viewer,
                channels: str = Query(..., description="comma-separated channel names"),
                points: int = Query(1000, ge=2, le=200_000), raw: bool = False):
    """Several channels of one trial in one call (a dashboard plot), each downsampled alike."""
    out = {}
    for channel in [c for c in channels.split(",") if c][:100]:
        t, v, n = service.read_channel(session, trial_id, channel, None if raw else points)
        out[channel] = dict(channel=channel, n=n, downsampled=len(v) < n, t=t, values=v, encoding="json")
    return ArrayJSONResponse(out)


@router.get("/{trial_id}/traces/{channel:path}", response_model=TraceOut)
def read_trace(trial_id: int, channel: str, session: SessionDep, _: Viewer,
               points: int = Query(1000, ge=2, le=200_000, description="at most this many points (min/max kept)"),
               raw: bool = Query(False, description="every stored sample, no downsampling"),
               encoding: Literal["json", "base64"] = "json"):
    t, v, n = service.read_channel(session, trial_id, channel, None if raw else points)
    if encoding == "base64":
        body = dict(channel=channel, n=n, downsampled=len(v) < n, t=encode_array(t), values=encode_array(v),
                    encoding="base64-f8")
    else:
        body = dict(channel=channel, n=n, downsampled=len(v) < n, t=t, values=v, encoding="json")
    return ArrayJSONResponse(body)  # already plain data: skip a second validation pass over the arrays
