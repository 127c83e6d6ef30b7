from __future__ import annotations

from datetime import datetime
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from backend.bounds import Text


class UserCreate(BaseModel):
    name: Text = Field(min_length=1, max_length=100)
    role: Literal["viewer", "annotator", "admin"] = "viewer"


class UserOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    name: str
    role: str
    created_at: datetime


class RoleChange(BaseModel):
    role: Literal["viewer", "annotator", "admin"]


class TokenCreate(BaseModel):
    label: Text = Field("", max_length=100)


class TokenOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    user_id: int
    prefix: str
    label: str
    created_at: datetime
    revoked_at: datetime | None


class IssuedToken(BaseModel):
    """The plaintext token appears only in this response."""
    user: UserOut
    token_id: int
    token: str


class SessionOut(BaseModel):
    user: UserOut
    expires_at: datetime = Field(description="when the session cookie ends (each page of the dashboard renews it)")
