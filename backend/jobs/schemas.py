from __future__ import annotations

from datetime import datetime

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, StringConstraints

from backend.bounds import INT64_MAX, Id, Text
from backend.settings import QUEUE_NAME
from fardp.vocabulary.tasks import TASK_NAMES
from fardp.pipeline import STAGE_ORDER
from fardp.policies.registry import DEFAULT_METHOD, method_names


QueueName = Annotated[str, StringConstraints(pattern=QUEUE_NAME.pattern)]  # as FARDP_STAGE_QUEUES checks it
StageName = Annotated[str, StringConstraints(min_length=1, max_length=50)]


class JobCreate(BaseModel):
    task: Text = Field(json_schema_extra={"enum": list(TASK_NAMES)})
    method: Text = Field(DEFAULT_METHOD, json_schema_extra={"enum": method_names()})
    preset: Text = Field("tiny", max_length=200, description="a name from configs/ (GET /meta: presets), or a .yaml "
                        "path under a folder an admin allows (FARDP_PRESET_DIRS)")
    overrides: list[Text] = Field(default_factory=list, max_length=200,
                                 description="dotted key=value overrides, e.g. demos.episodes=8")
    stages: list[Text] = Field(default_factory=lambda: list(STAGE_ORDER), min_length=1, max_length=20)
    seed: int = Field(0, ge=0, le=INT64_MAX, description="non-negative (numpy and torch generators take it)")
    experiment_id: Id | None = None
    from_job: Id | None = Field(None, description="a finished job of the same task and method whose run folder "
                                "this job builds on: the stages before the first one named here are reused from it "
                                "read-only (its demos, Stage 1, 2 and 3 checkpoints), e.g. stages [\"eval\"] to "
                                "evaluate it again with runtime overrides")
    queue: QueueName | None = Field(None, description="the Celery queue (machine kind: cpu, gpu, a named pool) the "
                                    "job's stages run from; default: the lab's queue (FARDP_QUEUE)")
    stage_queues: dict[StageName, QueueName] = Field(
        default_factory=dict, max_length=20, description="a queue per stage, e.g. {\"eval\": \"cpu\"}: that stage "
        "runs on a worker serving it; a stage not named here follows FARDP_STAGE_QUEUES, then queue")


class JobStageOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    name: str
    position: int
    status: str
    queue: str | None = Field(None, description="the queue (machine kind) the stage runs from")
    host: str | None = Field(None, description="the worker (host:pid) that ran it")
    progress: float
    result: dict | None
    started_at: datetime | None
    finished_at: datetime | None


class JobOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    experiment_id: int | None
    grid_cell: dict | None = Field(None, description="the experiment grid cell this job runs, if any")
    launched_by: str | None = Field(None, description="the name of the user whose token launched the job")
    from_job: int | None = Field(None, description="the job whose run folder this one builds on (its reused stages)")
    task: str
    method: str
    preset: str
    overrides: list[str]
    seed: int
    config_key: str | None = Field(description="short hash of the resolved config minus keys that do not change "
                                   "behaviour (backend.config_key)")
    status: str
    cancel_requested: bool
    attempt: int
    worker: str | None
    queue: str | None = Field(None, description="the queue the job waits on, or its running stage's")
    queue_served: bool | None = Field(None, description="for a queued job: whether a live worker serves its queue "
                                      "(false: it waits until a worker for that queue starts)")
    heartbeat_at: datetime | None
    current_stage: str | None
    progress: float
    message: str
    metrics: dict
    error: str | None
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    updated_at: datetime
    stages: list[JobStageOut]


class JobDetail(JobOut):
    config: dict
    log_tail: str
    metrics_history: list[dict]


class JobMove(BaseModel):
    experiment_id: Id | None = Field(description="the experiment to move the job (and its trials) into; null: none")
