from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel, ConfigDict, Field

from backend.bounds import MAX_EVAL_TRIALS, Text
from fardp.vocabulary.tasks import TASK_NAMES
from fardp.pipeline import STAGE_ORDER
from fardp.policies.registry import method_names
from fardp.seeds import BLOCKS

MAX_CELLS = 200  # one job per cell: a grid larger than this is a typo, not an experiment


class ExperimentGrid(BaseModel):
    """Methods x tasks x override sets; each cell becomes one job with ``trials`` eval trials on the seed
    block's first seeds, so every cell runs the same seeds (paired comparisons, McNemar's test)."""

    methods: list[Text] = Field(min_length=1, max_length=20, json_schema_extra={"items": {"enum": method_names()}})
    tasks: list[Text] = Field(min_length=1, max_length=10, json_schema_extra={"items": {"enum": list(TASK_NAMES)}})
    override_sets: list[list[Text]] = Field(default_factory=lambda: [[]], min_length=1, max_length=20,
                                            description="each a list of key=value overrides; [[]] = the preset")
    trials: int = Field(20, ge=1, le=MAX_EVAL_TRIALS, description="eval trials per cell")
    seed_block: Text = Field("development", json_schema_extra={"enum": list(BLOCKS)},
                             description="the protocol's seed block (fardp.seeds) the eval seeds come from")
    preset: Text = Field("tiny", max_length=200)
    stages: list[Text] = Field(default_factory=lambda: list(STAGE_ORDER), min_length=1, max_length=20)


class ExperimentCreate(BaseModel):
    name: Text = Field(min_length=1, max_length=200)
    description: Text = Field("", max_length=100_000)
    grid: ExperimentGrid | None = Field(None, description="launch it with POST /experiments/{id}/launch")


class ExperimentOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    name: str
    description: str
    created_at: datetime
    grid: dict | None = None
    launched_at: datetime | None = None


class CellResult(BaseModel):
    k: int
    n: int = Field(description="trials that ended (aborted ones are not counted)")
    rate: float | None
    ci_low: float
    ci_high: float
    aborted: int


class GridCell(BaseModel):
    method: str
    task: str
    override_set: int = Field(description="index into the grid's override_sets")
    overrides: list[str]
    job_id: int | None
    status: str | None = Field(description="the job's status; null before the grid is launched")
    progress: float | None
    result: CellResult | None = Field(None, description="success k/n of the job's trials (as annotated), with "
                                        "the Wilson 95% interval; null before the job has a trial")


class GridProgress(BaseModel):
    experiment_id: int
    launched_at: datetime | None
    cells: list[GridCell]
    counts: dict[str, int] = Field(description="cells per job status, most first (\"not launched\" before the launch, \"no job\" for a cell whose job was moved out)")
    other_jobs: list[int] = Field(description="jobs moved into this experiment that are no grid cell")
