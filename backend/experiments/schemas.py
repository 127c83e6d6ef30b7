from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel, ConfigDict, Field

from backend.bounds import Text


class ExperimentCreate(BaseModel):
    name: Text = Field(min_length=1, max_length=200)
    description: Text = Field("", max_length=100_000)


class ExperimentOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    name: str
    description: str
    created_at: datetime
