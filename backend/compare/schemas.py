from __future__ import annotations

from typing import Any

from pydantic import BaseModel, Field


class Side(BaseModel):
    kind: str = Field(description="job | experiment")
    id: int
    label: str
    reused: list[str] = Field(default_factory=list, description="a job's stages reused from its source job (they "
                              "trained there: their loss curves are the source job's)")
    from_job: int | None = Field(None, description="the job those stages were reused from")


class Group(BaseModel):
    """A column of the success tables: a side's trials of one row (a method or a named variant), one config key
    and one training seed (and, for an experiment's grid, one override set): never pooled across rows, configs,
    trained networks or override sets, so McNemar pairs each seed with its own trial."""

    side: int = Field(description="index into sides")
    label: str
    method: str | None
    row: str | None = Field(None, description="the table row (e.g. fardp_eq3, a variant of fardp)")
    config_key: str | None = None
    train_seed: int | None = Field(None, description="the training seed of the network that ran these trials")
    override_set: int | None = None


class ConfigDifference(BaseModel):
    key: str = Field(description="dotted config key")
    values: list[Any] = Field(description="its value per side (null where a side has no such key)")


class LossCurve(BaseModel):
    side: int
    stage: str
    key: str = Field(description="the metric, e.g. loss or loss_l")
    x: list[float] = Field(description="the stage's own step")
    y: list[float]


class Cell(BaseModel):
    k: int
    n: int = Field(description="trials that ended (aborted ones are not counted)")
    rate: float | None
    ci_low: float
    ci_high: float
    aborted: int


class SuccessRow(BaseModel):
    task: str
    cells: list[Cell] = Field(description="one per group")


class McNemar(BaseModel):
    n: int = Field(description="the pairs used: seeds of this task that both groups ran")
    both: int
    only_a: int
    only_b: int
    p_value: float


class PairTest(BaseModel):
    task: str
    a: int = Field(description="group index")
    b: int
    fisher_p: float = Field(description="Fisher's exact test, two-sided")
    mcnemar: McNemar | None = Field(description="McNemar's exact test on the seeds both ran; null if none shared")


class LaneCount(BaseModel):
    group: int
    task: str
    n: int
    lanes: dict[str, int]


class PairedSeed(BaseModel):
    task: str
    seed: int
    trials: list[int | None] = Field(description="a trial id per group (null where the group did not run the seed)")


class CompareOut(BaseModel):
    sides: list[Side]
    groups: list[Group]
    config_diff: list[ConfigDifference]
    config_same: int = Field(description="keys with one value on every side")
    losses: list[LossCurve]
    success: list[SuccessRow]
    tests: list[PairTest]
    lanes: list[LaneCount]
    paired_seeds: list[PairedSeed] = Field(description="seeds two or more groups ran, for the trace overlay")
