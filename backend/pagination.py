"""``Page[T]``: every list endpoint returns items plus the total, with a capped page size."""
from __future__ import annotations

from typing import Generic, TypeVar

from fastapi import Query
from pydantic import BaseModel
from sqlalchemy import Select, func, select
from sqlalchemy.orm import Session

T = TypeVar("T")
MAX_LIMIT = 500


class Page(BaseModel, Generic[T]):
    items: list[T]
    total: int
    offset: int
    limit: int


class PageParams(BaseModel):
    offset: int = 0
    limit: int = 50


def page_params(offset: int = Query(0, ge=0, le=2**31 - 1), limit: int = Query(50, ge=1, le=MAX_LIMIT)) -> PageParams:
    return PageParams(offset=offset, limit=limit)


def paginate(session: Session, stmt: Select, params: PageParams) -> Page:
    """One page of ``stmt``'s rows with the total count; the endpoint's response_model types the items."""
    total = session.scalar(select(func.count()).select_from(stmt.order_by(None).subquery()))
    rows = session.scalars(stmt.offset(params.offset).limit(params.limit)).all()
    return Page(items=list(rows), total=int(total or 0), offset=params.offset, limit=params.limit)
