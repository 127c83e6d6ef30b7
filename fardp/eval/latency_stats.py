"""Latency as a distribution over a row's trials (issue 42): mean, median, 90th and 99th percentile of each
per-trial latency field of the cell JSONL, and a comparison that names the statistic and the field it uses.

What each field is (one number per trial, from :func:`fardp.eval.trial_rows.trial_row`):

- ``latency_charged_median_ms``: the median charged latency of the trial's policy calls (every committed row);
- ``latency_charged_mean_ms`` / ``_p90_ms`` / ``_p99_ms``: the mean, 90th and 99th percentile of a call within the
  trial, and ``compute_charged_s`` the trial's charged compute (the sum over its calls): rows written since
  issue 42 only; older rows have null there, and their statistics say n = 0 rather than borrowing the median.

So "the p90 of latency_charged_median_ms" is the 90th percentile over trials of each trial's median call, not
the 90th percentile of all calls; the call-level tail of a trial is ``latency_charged_p90_ms`` (averaged or
ranked over trials by the statistic named beside it).
"""
from __future__ import annotations

from dataclasses import dataclass

from fardp.eval.stats import LATENCY_STATISTICS, distribution
from fardp.eval.trial_rows import CHARGED_FIELDS

LATENCY_FIELDS = ("latency_charged_median_ms",) + CHARGED_FIELDS


def row_latency(rows: list[dict], fields=LATENCY_FIELDS) -> dict[str, dict]:
    """field -> {n, mean, median, p90, p99} over the trials (of any number of cells) that have it."""
    return {f: distribution(r.get(f) for r in rows) for f in fields}


@dataclass(frozen=True)
class LatencyComparison:
    field: str
    statistic: str
    a: float | None
    b: float | None

    @property
    def ratio(self) -> float | None:
        """a / b: how many times B's cost A pays (below 1: A is cheaper)."""
        return None if not self.a or not self.b else self.a / self.b

    def text(self) -> str:
        if self.ratio is None:
            return f"{self.statistic} of {self.field}: unavailable (no trials with it)"
        return f"{self.statistic} of {self.field}: {self.a:.1f} vs {self.b:.1f} ({self.ratio:.2f}x)"


def compare_latency(rows_a: list[dict], rows_b: list[dict], statistic: str,
                    field: str = "latency_charged_median_ms") -> LatencyComparison:
    """A latency claim's comparison of two rows, by the statistic it names over the trials' ``field``."""
    if statistic not in LATENCY_STATISTICS:
        raise ValueError(f"statistic must be one of {', '.join(LATENCY_STATISTICS)}, not {statistic!r}")
    if field not in LATENCY_FIELDS:
        raise ValueError(f"field must be one of {', '.join(LATENCY_FIELDS)}, not {field!r}")
    return LatencyComparison(field, statistic, distribution(r.get(field) for r in rows_a)[statistic],
                             distribution(r.get(field) for r in rows_b)[statistic])
