from __future__ import annotations

from pathlib import Path
from typing import Annotated

from fastapi import APIRouter, Depends
from fastapi.responses import FileResponse
from starlette.background import BackgroundTask

from backend.bounds import PathId, QueryId
from backend.artifacts import service
from backend.artifacts.store import ArtifactStore, CorruptObject, StoreError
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
    """The checkpoint's bytes from the artifact store, checked against its sha256 (409 naming a corrupted object)."""
    row = service.get(session, checkpoint_id)
    store = ArtifactStore.from_settings(settings)
    try:
        path, temporary = store.verified_local_copy(row.path, row.sha256)
    except FileNotFoundError:
        raise AppError(f"checkpoint {checkpoint_id}: file {row.path} is missing from the artifact store", 410)
    except CorruptObject as e:
        raise AppError(f"checkpoint {checkpoint_id}: {e}", 409)
    except StoreError as e:
        raise AppError(f"checkpoint {checkpoint_id}: {e}", 503)
    return FileResponse(path, filename=Path(row.path).name,
                        background=BackgroundTask(path.unlink, missing_ok=True) if temporary else None)
