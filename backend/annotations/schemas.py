from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel, ConfigDict, Field


class AnnotationIn(BaseModel):
    outcome: str
    failure_category: str | None = None
    lane: str | None = None
    note: str = Field("", max_length=10_000)


class AnnotationOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    trial_id: int
    user_id: int | None
    user_name: str | None = None
    created_at: datetime
    outcome: str
    failure_category: str | None
    lane: str | None
    note: str
