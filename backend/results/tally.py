"""Success k/n over trials that ended, with the aborted ones counted apart, and its Wilson 95% interval: the one
count behind every success rate the lab shows (results summary, grouped results, compare cells), so that an
aborted trial is never a failure in one view and left out in another."""
from __future__ import annotations

from dataclasses import dataclass

from fardp.eval.stats import wilson


@dataclass
class Tally:
    k: int = 0  # successes
    n: int = 0  # trials that ended (success or failure)
    aborted: int = 0  # stopped before the harness judged them: not in n

    def add(self, outcome: str | None, count: int = 1) -> bool:
        """Count ``count`` trials with ``outcome``; False for aborted ones (they enter no distribution)."""
        if outcome == "aborted":
            self.aborted += count
            return False
        self.n += count
        self.k += count if outcome == "success" else 0
        return True

    @property
    def rate(self) -> float | None:
        return self.k / self.n if self.n else None

    def fields(self) -> dict:
        """k, n, rate, ci_low, ci_high, aborted: the fields the rate schemas share."""
        lo, hi = wilson(self.k, self.n)
        return {"k": self.k, "n": self.n, "rate": self.rate, "ci_low": lo, "ci_high": hi, "aborted": self.aborted}
