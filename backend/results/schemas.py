from __future__ import annotations

from pydantic import BaseModel, Field


class SuccessRate(BaseModel):
    row: str = Field(description="the table row (a method, or a named variant such as fardp_eq3): never pooled "
                     "with another row")
    method: str = Field(description="the registered method the row runs")
    task: str
    k: int = Field(description="successes")
    n: int = Field(description="trials that finished (aborted trials are not counted)")
    rate: float | None
    ci_low: float = Field(description="Wilson 95% interval")
    ci_high: float
    aborted: int
    lanes: dict[str, int] = Field(description="pre-contact lane counts; 'none' = no contact reached")
    failures: dict[str, int] = Field(description="failure category counts")
    config_keys: list[str | None] = Field(default_factory=list, description="the distinct config keys pooled here "
                                          "(null: trials without a known config); more than one: a mixed cell")
    train_seeds: list[int | None] = Field(default_factory=list, description="the training seeds of the networks "
                                          "pooled here; more than one: replicates, flagged")


class PairwiseTest(BaseModel):
    task: str
    row_a: str
    row_b: str
    p_value: float = Field(description="two-sided Fisher exact test of the success rates")


class ResultsSummary(BaseModel):
    rates: list[SuccessRate]
    pairwise: list[PairwiseTest]
    trials: int


class ResultGroup(BaseModel):
    """One cell of a grouped result: the values of the chosen keys, then k/n and what was pooled."""
    group: dict[str, str | int | float | None] = Field(description="the cell's value of each group_by key (null: "
                                                       "trials without one, e.g. no τ or no experiment)")
    k: int
    n: int = Field(description="trials that finished (aborted trials are not counted)")
    rate: float | None
    ci_low: float = Field(description="Wilson 95% interval")
    ci_high: float
    aborted: int
    config_keys: dict[str, int] = Field(description="trials per config key in this cell ('' = no config known)")
    mixed_configs: bool = Field(description="the cell pools trials of more than one config key")
    train_seeds: dict[str, int] = Field(default_factory=dict, description="trials per training seed in this cell "
                                        "('' = not known)")
    mixed_train_seeds: bool = Field(False, description="the cell pools trials of more than one trained network "
                                    "(replicates): group by train_seed to split them")


class ResultGroups(BaseModel):
    group_by: list[str] = Field(description="the keys the rows are grouped by, in order (source is added when "
                                "no source is chosen: sim and real are never pooled)")
    rows: list[ResultGroup]
    trials: int
