"""Input types with the bounds of what the database can hold, so that a value out of range is a 422 naming
its field on every backend (never an overflow inside SQLite or PostgreSQL, i.e. a 500):

- ids are 32-bit on PostgreSQL (``integer``), seeds are 64-bit (``bigint``);
- text must not contain NUL (PostgreSQL text cannot) or lone surrogates (not UTF-8);
- timestamps in filters must carry a time zone and stay in range once converted to UTC.
"""
from __future__ import annotations

from datetime import datetime, timezone
from typing import Annotated

from fastapi import Path, Query
from pydantic import AfterValidator, AwareDatetime, Field

INT32_MAX = 2**31 - 1
INT64_MIN, INT64_MAX = -(2**63), 2**63 - 1
MAX_EVAL_TRIALS = 10_000  # a job's eval.trials and a grid's trials (backend.jobs.overrides.RANGES)


def _text(value: str) -> str:
    if "\x00" in value:
        raise ValueError("must not contain a NUL character (\\u0000)")
    try:
        value.encode("utf-8")
    except UnicodeEncodeError:
        raise ValueError("must be valid Unicode (a lone surrogate is not)") from None
    return value


def _utc(value: datetime) -> datetime:
    try:
        return value.astimezone(timezone.utc)
    except (OverflowError, ValueError):
        raise ValueError("is out of range once converted to UTC") from None


Text = Annotated[str, AfterValidator(_text)]
Id = Annotated[int, Field(ge=0, le=INT32_MAX)]
Seed = Annotated[int, Field(ge=INT64_MIN, le=INT64_MAX)]
PathId = Annotated[int, Path(ge=0, le=INT32_MAX)]
QueryId = Annotated[int | None, Query(ge=0, le=INT32_MAX)]
Instant = Annotated[AwareDatetime, AfterValidator(_utc)]
QueryInstant = Annotated[Instant | None, Query(description="ISO 8601 with a time zone, e.g. 2026-01-31T12:00:00Z")]
