from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel, ConfigDict, Field

from backend.bounds import Text
from fardp.records import FAILURE_CATEGORIES, LANES, OUTCOMES


class AnnotationIn(BaseModel):
    outcome: Text = Field(json_schema_extra={"enum": list(OUTCOMES)})
    failure_category: Text | None = Field(None, json_schema_extra={"enum": [*FAILURE_CATEGORIES, None]})
    lane: Text | None = Field(None, json_schema_extra={"enum": [*LANES, None]})
    note: Text = Field("", max_length=10_000)
    confirm_override: bool = Field(False, description="required to give a simulator-judged trial (source sim or "
                                   "rehearsal) another outcome than the simulator's; without it that is a 409")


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
