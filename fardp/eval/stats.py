"""Statistics for success rates on small, seed-paired samples, from scipy and statsmodels (never hand-rolled):
Wilson intervals, Fisher's exact test for two cells, McNemar's exact test when two cells ran the same seeds,
Cochran-Mantel-Haenszel pooled over tasks, and the n per cell that would give 80% power."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def wilson(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval for k successes out of n (0..1); (0, 1) when n = 0."""
    if n == 0:
        return 0.0, 1.0
    from scipy.stats import binomtest

    ci = binomtest(int(k), int(n)).proportion_ci(confidence_level=confidence, method="wilson")
    return float(ci.low), float(ci.high)


def fisher_exact(k1: int, n1: int, k2: int, n2: int) -> float:
    """Two-sided Fisher exact p-value for successes k1/n1 vs k2/n2."""
    from scipy.stats import fisher_exact as _fisher

    return float(_fisher([[k1, n1 - k1], [k2, n2 - k2]], alternative="two-sided").pvalue)


@dataclass
class Paired:
    """Two cells' outcomes on the seeds both ran: n pairs, b = only A succeeded, c = only B succeeded."""

    n: int
    both: int
    b: int
    c: int
    pvalue: float  # McNemar's exact (binomial) test on the discordant pairs

    @property
    def difference(self) -> float:
        return (self.b - self.c) / self.n if self.n else 0.0


def mcnemar_paired(a: dict[int, bool], b: dict[int, bool]) -> Paired | None:
    """McNemar's exact test on the seeds that two cells share (seed -> success); None if they share none."""
    from statsmodels.stats.contingency_tables import mcnemar

    seeds = sorted(set(a) & set(b))
    if not seeds:
        return None
    both = sum(a[s] and b[s] for s in seeds)
    only_a = sum(a[s] and not b[s] for s in seeds)
    only_b = sum(b[s] and not a[s] for s in seeds)
    neither = len(seeds) - both - only_a - only_b
    p = 1.0 if only_a + only_b == 0 else float(mcnemar([[both, only_a], [only_b, neither]], exact=True).pvalue)
    return Paired(n=len(seeds), both=both, b=only_a, c=only_b, pvalue=p)


@dataclass
class Pooled:
    """A pooled comparison of two methods over tasks (strata)."""

    difference: float  # Mantel-Haenszel weighted risk difference, A minus B
    ci: tuple[float, float]  # its 95% interval
    pvalue: float  # Cochran-Mantel-Haenszel test of a common odds ratio of 1 (Fisher's exact for one stratum)
    rate_a: float
    rate_b: float
    n_a: int
    n_b: int
    strata: int


def pooled_difference(cells: list[tuple[int, int, int, int]]) -> Pooled:
    """cells: (k_a, n_a, k_b, n_b) per task. The CMH test pools the tasks without letting an easy task's rate
    stand in for a hard one's; with one task it is Fisher's exact test."""
    cells = [c for c in cells if c[1] > 0 and c[3] > 0]
    if not cells:
        raise ValueError("no task has trials of both methods")
    ka, na, kb, nb = (sum(c[i] for c in cells) for i in range(4))
    # Mantel-Haenszel risk difference and its variance (Greenland & Robins 1985 / Sato's estimator)
    w = [c[1] * c[3] / (c[1] + c[3]) for c in cells]
    d = [c[0] / c[1] - c[2] / c[3] for c in cells]
    diff = sum(wi * di for wi, di in zip(w, d)) / sum(w)
    var = sum(wi ** 2 * (c[0] / c[1] * (1 - c[0] / c[1]) / c[1] + c[2] / c[3] * (1 - c[2] / c[3]) / c[3])
              for wi, c in zip(w, cells)) / sum(w) ** 2
    half = 1.959963984540054 * math.sqrt(var) if var > 0 else _zero_variance_half(ka + kb, na + nb)
    if len(cells) == 1:
        p = fisher_exact(*cells[0])
    else:
        from statsmodels.stats.contingency_tables import StratifiedTable

        tables = [np.array([[c[0], c[1] - c[0]], [c[2], c[3] - c[2]]], dtype=float) for c in cells]
        if all(t[:, 0].sum() in (0, t.sum()) for t in tables):  # every task all-success or all-failure
            p = 1.0
        else:
            p = float(StratifiedTable(tables).test_null_odds(correction=True).pvalue)
    return Pooled(difference=diff, ci=(max(-1.0, diff - half), min(1.0, diff + half)), pvalue=p,
                  rate_a=ka / na, rate_b=kb / nb, n_a=na, n_b=nb, strata=len(cells))


def _zero_variance_half(k: int, n: int) -> float:
    """All cells at 0% or 100%: a Wald interval collapses to a point, so widen it by Wilson's half-width."""
    lo, hi = wilson(k, n)
    return (hi - lo) / 2


def n_for_power(p_a: float, p_b: float, power: float = 0.8, alpha: float = 0.05) -> int | None:
    """Trials per method that a two-sided test of two proportions needs for ``power`` at these rates
    (Cohen's h, statsmodels' normal power); None when the rates are equal (no n decides a zero effect)."""
    from statsmodels.stats.power import NormalIndPower
    from statsmodels.stats.proportion import proportion_effectsize

    # rates of exactly 0 or 1 give an infinite arcsine effect: shrink them by half a trial of 100
    p_a, p_b = (min(max(p, 0.005), 0.995) for p in (p_a, p_b))
    h = abs(proportion_effectsize(p_a, p_b))
    if h < 1e-9:
        return None
    return int(math.ceil(NormalIndPower().solve_power(effect_size=h, power=power, alpha=alpha, ratio=1.0)))


def lane_entropy(counts: dict[str, int]) -> float:
    """Shannon entropy (bits) of a lane distribution: 2.0 = all four lanes equally, 0 = one lane."""
    from scipy.stats import entropy

    c = np.array([v for v in counts.values() if v > 0], dtype=float)
    return float(entropy(c, base=2)) if c.sum() > 0 else 0.0
