from __future__ import annotations

from datetime import datetime
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from backend.bounds import Id, Seed, Text
from backend.jsonsafe import first_non_finite
from fardp.records import FAILURE_CATEGORIES, LANES, OUTCOMES, SOURCES
from fardp.vocabulary.tasks import TASK_NAMES
from fardp.policies.registry import method_names


def _enum(values) -> dict:
    """Documents the choices in the OpenAPI schema; the service checks them with a message naming the field."""
    return {"enum": list(values)}

CHANNEL_PATTERN = r"^[A-Za-z0-9_.:/\-\[\]]{1,100}$"


class TraceIn(BaseModel):
    """One channel. ``values``/``t`` are base64 little-endian floats (fast) or JSON lists.
    Give either ``t`` (seconds, float64) or ``rate_hz`` (uniform samples from ``t0``)."""

    channel: str = Field(pattern=CHANNEL_PATTERN)
    dtype: Literal["f4", "f8"] = "f8"
    values: str | list[float]
    t: str | list[float] | None = None
    t0: float = Field(0.0, ge=-1e12, le=1e12, allow_inf_nan=False)
    rate_hz: float | None = Field(None, ge=1e-6, le=1e9, allow_inf_nan=False)


class TrialIn(BaseModel):
    uid: str = Field(min_length=8, max_length=64, pattern=r"^[A-Za-z0-9_\-]+$")
    task: Text = Field(json_schema_extra=_enum(TASK_NAMES))
    method: Text = Field(json_schema_extra=_enum(method_names()))
    outcome: Text = Field(json_schema_extra=_enum(OUTCOMES))
    source: Text = Field("sim", json_schema_extra=_enum(SOURCES))
    seed: Seed | None = None
    failure_category: Text | None = Field(None, json_schema_extra=_enum([*FAILURE_CATEGORIES, None]))
    lane: Text | None = Field(None, json_schema_extra=_enum([*LANES, None]))
    duration_s: float = Field(0.0, ge=0, le=1e9, allow_inf_nan=False)
    abort_reason: Text | None = Field(None, max_length=10_000)
    info: dict = Field(default_factory=dict)
    config: dict = Field(default_factory=dict)
    experiment_id: Id | None = None
    job_id: Id | None = None
    traces: list[TraceIn] = Field(default_factory=list, max_length=500)

    @field_validator("info", "config")
    @classmethod
    def _finite(cls, value: dict) -> dict:
        bad = first_non_finite(value)
        if bad is not None:
            raise ValueError(f"{bad} is NaN or infinite (JSON has no such numbers)")
        return value


class TrialBulkIn(BaseModel):
    trials: list[TrialIn] = Field(max_length=1000)


class TrialOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    uid: str
    experiment_id: int | None
    job_id: int | None
    task: str
    method: str
    source: str
    seed: int | None
    outcome: str
    failure_category: str | None
    lane: str | None
    duration_s: float
    abort_reason: str | None
    info: dict
    eff_outcome: str = Field(description="the outcome that counts: the newest annotation's, else the run's")
    eff_failure_category: str | None
    eff_lane: str | None
    annotation_count: int
    config_key: str | None = Field(description="short hash of the config minus keys that do not change behaviour "
                                   "(backend.config_key); null when no config is known")
    tau: float | None = Field(description="the threshold τ the trial ran with (info.tau, else runtime.tau, else stage2.tau)")
    row: str | None = Field(None, description="the table row (info.row, e.g. the variant fardp_eq3; else the method)")
    train_seed: int | None = Field(None, description="the training seed of the network that ran it (info.train_seed, "
                                   "else the config's stage1.optim.seed)")
    created_at: datetime


class TrialDetail(TrialOut):
    config: dict
    channels: list["ChannelInfo"]


class ChannelInfo(BaseModel):
    channel: str
    n: int
    dtype: str
    rate_hz: float | None
    vmin: float | None
    vmax: float | None


class IngestResult(BaseModel):
    trial: TrialOut
    created: bool = Field(description="false when a trial with this uid already existed (retried upload)")


class BulkIngestResult(BaseModel):
    created: int
    existing: int
    ids: list[int]


class TraceOut(BaseModel):
    channel: str
    n: int = Field(description="samples stored")
    downsampled: bool
    t: list[float] | str
    values: list[float] | str
    encoding: Literal["json", "base64-f8"]
    offset: int = Field(0, description="raw reads: the index of the first sample returned")
    next_offset: int | None = Field(None, description="raw reads: where the next page starts; null at the end")


class ViewerTicket(BaseModel):
    ticket: str
    expires_at: datetime
    websocket_path: str = Field(description="append to ws://<viewer host>:<viewer port>")
