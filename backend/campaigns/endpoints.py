"""The campaign API: the campaign page's JSON (live cells, tables, verdicts) and the per-trial download;
submitting, pausing and resuming need an annotator (they queue jobs, as a job submission does)."""
from __future__ import annotations

import json

from fastapi import APIRouter, Request
from fastapi.responses import StreamingResponse
from pydantic import BaseModel, Field
from sqlalchemy import select

from backend.auth.deps import Annotator, Viewer
from backend.campaigns import report, service
from backend.campaigns.models import Campaign
from backend.deps import SessionDep

router = APIRouter(prefix="/campaigns", tags=["campaigns"])


class CampaignScope(BaseModel):
    rows: list[str] | None = Field(None, max_length=100, description="rows of the spec to run now [all]")
    tasks: list[str] | None = Field(None, max_length=100, description="tasks of the spec to run now [all]")
    train_seeds: list[int] | None = Field(None, max_length=100, description="training seeds to run now [all]")


class CampaignSubmit(BaseModel):
    spec: str = Field(max_length=200_000, description="the campaign spec as YAML (campaigns/*.yaml)")
    scope: CampaignScope | None = Field(None, description="run only this part now; the spec and its cells stay "
                                                          "whole, and a later submission without it runs the rest")


def _summary(c: Campaign) -> dict:
    return {"id": c.id, "name": c.name, "status": c.status, "experiment_id": c.experiment_id, "scope": c.scope,
            "created_at": c.created_at, "updated_at": c.updated_at}


@router.get("")
def list_(session: SessionDep, _: Viewer):
    return {"items": [_summary(c) for c in session.scalars(select(Campaign).order_by(Campaign.id))]}


@router.post("", status_code=201)
def submit(body: CampaignSubmit, request: Request, session: SessionDep, user: Annotator):
    """Create a campaign from its spec, or extend the one of that name (its protocol unchanged: else 409)."""
    camp, created = service.submit(session, body.spec, user.id, request.app.state.dispatcher,
                                   request.app.state.settings,
                                   body.scope.model_dump(exclude_none=True) if body.scope else None)
    return {**_summary(camp), "created": [n.key for n in created]}


@router.get("/{campaign}")
def status(campaign: str, session: SessionDep, _: Viewer):
    """Every cell's state (waiting for what, queued, training at its stage and step, evaluating k of n, done)
    and the spec."""
    camp = service.get(session, campaign)
    return {**report.status(session, camp), "spec": camp.spec}


@router.get("/{campaign}/tables")
def tables(campaign: str, session: SessionDep, _: Viewer):
    """Tables I-III and the ablations per block, rows and columns in the docs' order, Wilson 95% intervals."""
    return report.tables(session, service.get(session, campaign))


@router.get("/{campaign}/cells")
def cells(campaign: str, session: SessionDep, _: Viewer):
    """One object per (row, task, training seed, block): row, task, k, n, Wilson 95%."""
    return {"cells": report.cells(session, service.get(session, campaign))}


@router.get("/{campaign}/verdicts")
def verdicts(campaign: str, session: SessionDep, _: Viewer):
    """The verdict of each paper claim per block, by the one statistics module (fardp.eval.verdicts)."""
    return {"blocks": report.verdicts(session, service.get(session, campaign))}


@router.get("/{campaign}/trials.jsonl")
def trials(campaign: str, session: SessionDep, _: Viewer):
    """Every per-trial row of the campaign as JSON lines (row, task, training seed, block, seed, outcome, ...)."""
    camp = service.get(session, campaign)
    rows = [json.dumps(r) + "\n" for r in report.trial_rows(session, camp)]
    return StreamingResponse(iter(rows), media_type="application/x-ndjson",
                             headers={"Content-Disposition": f'attachment; filename="{camp.name}-trials.jsonl"'})


@router.post("/{campaign}/pause")
def pause(campaign: str, session: SessionDep, _: Annotator):
    camp = service.get(session, campaign)
    return {**_summary(camp), "cancelled": service.pause(session, camp)}


@router.post("/{campaign}/resume")
def resume(campaign: str, request: Request, session: SessionDep, _: Annotator):
    camp = service.get(session, campaign)
    n, created = service.resume(session, camp, request.app.state.dispatcher, request.app.state.settings)
    return {**_summary(camp), "requeued": n, "created": [x.key for x in created]}
