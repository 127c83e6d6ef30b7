from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel, Field


class LineageCheckpoint(BaseModel):
    id: int
    sha256: str
    size_bytes: int
    source_path: str = Field(description="where the stage wrote it, relative to the run folder")
    parent_id: int | None = Field(None, description="the checkpoint it started from (e.g. Stage 2's Stage 1)")
    step: int | None = None
    final: bool = Field(description="the stage's newest checkpoint: what the next stages and the eval read")
    created_at: datetime


class LineageStage(BaseModel):
    name: str
    status: str
    commit: str | None = Field(None, description="the code the worker ran this stage with (git commit)")
    reused_from_job: int | None = Field(None, description="a reused stage (from_job): the job that ran it, whose "
                                        "checkpoints these are")
    checkpoints: list[LineageCheckpoint]


class LineageDemos(BaseModel):
    sha256: str | None = Field(None, description="fardp.data.episodes.dataset_hash of the demos the job trained on")
    episodes: int | None = None
    source: str | None = Field(None, description="the dataset a job's demos were copied from (demos.dataset)")


class JobLineage(BaseModel):
    job_id: int
    task: str
    method: str
    preset: str
    overrides: list[str]
    seed: int
    status: str
    experiment_id: int | None
    commits: list[str] = Field(description="the distinct commits its stages ran on, oldest first (normally one)")
    demos: LineageDemos | None = Field(None, description="null when the job had no demos stage or it has not run")
    stages: list[LineageStage]


class TrialLineage(BaseModel):
    trial_id: int
    uid: str
    source: str
    seed: int | None
    reported: dict = Field(description="what the trial itself recorded about its origin (its info's commit, "
                                       "checkpoint or demos keys, τ), e.g. for a robot trial uploaded without a job")
    job: JobLineage | None = Field(None, description="the job that produced it; null for a trial uploaded on its own")
