from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends
from fastapi.responses import FileResponse

from backend.bounds import PathId, QueryId
from backend.artifacts import service
from backend.artifacts.schemas import CheckpointOut
from backend.auth.deps import Viewer
from backend.deps import SessionDep, SettingsDep
from backend.errors import AppError
from backend.pagination import Page, PageParams, page_params, paginate

router = APIRouter(prefix="/checkpoints", tags=["checkpoints"])


@router.get("", response_model=Page[CheckpointOut])
def list_(session: SessionDep, _: Viewer, page: Annotated[PageParams, Depends(page_params)],
          job_id: QueryId = None, stage: str | None = None, sha256: str | None = None):
    return paginate(session, service.list_stmt(job_id, stage, sha256), page)


@router.get("/{checkpoint_id}", response_model=CheckpointOut)
def get(checkpoint_id: PathId, session: SessionDep, _: Viewer):
    return service.get(session, checkpoint_id)


@router.get("/{checkpoint_id}/file", response_class=FileResponse)
def download(checkpoint_id: PathId, session: SessionDep, settings: SettingsDep, _: Viewer):
    row = service.get(session, checkpoint_id)
    path = settings.resolved_artifact_root / row.path
    if not path.exists():
        raise AppError(f"checkpoint {checkpoint_id}: file {row.path} is missing from the artifact store", 410)
    return FileResponse(path, filename=path.name)
