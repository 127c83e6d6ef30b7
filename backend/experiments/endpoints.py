from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends

from backend.bounds import PathId
from backend.deps import Annotator, SessionDep, Viewer
from backend.experiments import service
from backend.experiments.schemas import ExperimentCreate, ExperimentOut
from backend.pagination import Page, PageParams, page_params, paginate

router = APIRouter(prefix="/experiments", tags=["experiments"])


@router.post("", response_model=ExperimentOut, status_code=201)
def create(body: ExperimentCreate, session: SessionDep, user: Annotator):
    return service.create(session, body.name, body.description, user.id)


@router.get("", response_model=Page[ExperimentOut])
def list_(session: SessionDep, _: Viewer, page: Annotated[PageParams, Depends(page_params)]):
    return paginate(session, service.list_stmt(), page)


@router.get("/{experiment_id}", response_model=ExperimentOut)
def get(experiment_id: PathId, session: SessionDep, _: Viewer):
    return service.get(session, experiment_id)
