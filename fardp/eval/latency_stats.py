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
from fardp.eval.tables import LABELS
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


# The figures of a latency table: (field, statistic over the trials, column); each over a row's trials.
TABLE_FIGURES = (("latency_charged_mean_ms", "mean", "mean step (ms)"),
                 ("latency_charged_median_ms", "median", "median step (ms)"),
                 ("latency_charged_p90_ms", "median", "90th-percentile step (ms)"),
                 ("latency_charged_p99_ms", "median", "99th-percentile step (ms)"),
                 ("compute_charged_s", "mean", "compute per trial (s)"))


def latency_table(rows: dict[str, list[dict]], caption: str, against: str = "implicit_rdp") -> list[str]:
    """Markdown: each row's charged control-step latency as a distribution over its trials: the mean of each
    trial's mean step, the median of its median step, the medians of its 90th and 99th percentiles, the mean of its
    charged compute, each with how many times less than ``against``'s. ``caption`` opens the sentence above the
    table (what trials these are); the ratio's meaning is appended."""
    stats = {row: row_latency(trials) for row, trials in rows.items()}
    out = [f"{caption}; × = how many times less than {LABELS.get(against, against)}):", "",
           "| row | trials | " + " | ".join(name for _, _, name in TABLE_FIGURES) + " |",
           "| --- | --- | " + " | ".join("---" for _ in TABLE_FIGURES) + " |"]
    for row, st in stats.items():
        cells = []
        for field, statistic, _ in TABLE_FIGURES:
            v, ref = st[field][statistic], stats[against][field][statistic] if against in stats else None
            cells.append("–" if v is None else f"{v:.3g}" + (f" ({ref / v:.1f}×)" if ref and v and row != against
                                                              else ""))
        out.append(f"| {LABELS.get(row, row)} | {st['latency_charged_median_ms']['n']} | " + " | ".join(cells) + " |")
    return out
