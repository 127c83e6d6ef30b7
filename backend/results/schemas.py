from __future__ import annotations

from pydantic import BaseModel, Field


class SuccessRate(BaseModel):
    method: str
    task: str
    k: int = Field(description="successes")
    n: int = Field(description="trials that finished (aborted trials are not counted)")
    rate: float | None
    ci_low: float = Field(description="Wilson 95% interval")
    ci_high: float
    aborted: int
    lanes: dict[str, int] = Field(description="pre-contact lane counts; 'none' = no contact reached")
    failures: dict[str, int] = Field(description="failure category counts")


class PairwiseTest(BaseModel):
    task: str
    method_a: str
    method_b: str
    p_value: float = Field(description="two-sided Fisher exact test of the success rates")


class ResultsSummary(BaseModel):
    rates: list[SuccessRate]
    pairwise: list[PairwiseTest]
    trials: int
