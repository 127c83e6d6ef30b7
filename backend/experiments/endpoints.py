from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, Request

from backend.bounds import PathId
from backend.auth.deps import Annotator, Viewer
from backend.deps import SessionDep
from backend.experiments import grid as grids
from backend.experiments import service
from backend.experiments.schemas import ExperimentCreate, ExperimentOut, GridProgress
from backend.pagination import Page, PageParams, page_params, paginate

router = APIRouter(prefix="/experiments", tags=["experiments"])


@router.post("", response_model=ExperimentOut, status_code=201)
def create(body: ExperimentCreate, request: Request, session: SessionDep, user: Annotator):
    """A named group of jobs; with a ``grid`` it can be launched as one job per cell."""
    grid = grids.validate(session, body.grid, request.app.state.settings) if body.grid is not None else None
    return service.create(session, body.name, body.description, user.id, grid)


@router.get("", response_model=Page[ExperimentOut])
def list_(session: SessionDep, _: Viewer, page: Annotated[PageParams, Depends(page_params)]):
    return paginate(session, service.list_stmt(), page)


@router.get("/{experiment_id}", response_model=ExperimentOut)
def get(experiment_id: PathId, session: SessionDep, _: Viewer):
    return service.get(session, experiment_id)


@router.get("/{experiment_id}/grid", response_model=GridProgress)
def grid_progress(experiment_id: PathId, session: SessionDep, _: Viewer):
    """Each cell with its job's status, and the jobs moved into the experiment from outside its grid."""
    return grids.progress(session, service.get(session, experiment_id))


@router.post("/{experiment_id}/launch", response_model=GridProgress)
def launch(experiment_id: PathId, request: Request, session: SessionDep, user: Annotator):
    """Queue one job per grid cell, once: launching a launched grid again queues nothing and answers its progress
    (an experiment without a grid is a 409)."""
    return grids.launch(session, service.get(session, experiment_id), user.id, request.app.state.dispatcher,
                        request.app.state.settings)
