from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel, ConfigDict


class CheckpointOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    job_id: int | None
    stage: str
    parent_id: int | None
    sha256: str
    path: str
    source_path: str
    size_bytes: int
    meta: dict
    created_at: datetime
