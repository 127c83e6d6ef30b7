from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends

from backend.bounds import PathId, QueryId
from backend.annotations import service
from backend.annotations.schemas import AnnotationIn, AnnotationOut
from backend.auth.deps import Annotator, Viewer
from backend.deps import SessionDep
from backend.pagination import Page, PageParams, page_params, paginate
from backend.trials.schemas import TrialOut

router = APIRouter(tags=["annotations"])


@router.post("/trials/{trial_id}/annotations", response_model=AnnotationOut, status_code=201)
def annotate(trial_id: PathId, body: AnnotationIn, session: SessionDep, user: Annotator):
    row = service.add(session, trial_id, body, user)
    return AnnotationOut.model_validate(row).model_copy(update={"user_name": user.name})


@router.get("/trials/{trial_id}/annotations", response_model=list[AnnotationOut])
def history(trial_id: PathId, session: SessionDep, _: Viewer):
    """Newest first; the first entry is the one that counts."""
    return [AnnotationOut.model_validate(a).model_copy(update={"user_name": name})
            for a, name in service.history(session, trial_id)]


@router.get("/annotations/queue", response_model=Page[TrialOut])
def queue(session: SessionDep, _: Viewer, page: Annotated[PageParams, Depends(page_params)],
          task: str | None = None, method: str | None = None, experiment_id: QueryId = None):
    return paginate(session, service.queue_stmt(task, method, experiment_id), page)
