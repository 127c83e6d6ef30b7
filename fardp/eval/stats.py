"""Statistics for success rates on small, seed-paired samples, from scipy and statsmodels (never hand-rolled):
Wilson intervals, Fisher's exact test for two cells, McNemar's exact test when two cells ran the same seeds,
Cochran-Mantel-Haenszel pooled over tasks (or task x training seed), the n per cell that would give 80% power,
equivalence by TOST at a declared margin, a bootstrap interval over training seeds, whether several networks of
one cell succeed alike (Cochran's Q), and latency distributions."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def ceil_n(x) -> int | None:
    """A trial count rounded up, or None where the power arithmetic gave no finite number (equal or empty
    rates make statsmodels' solvers return NaN): "the n it would need" is then unknown, never an error."""
    x = float(x)
    return int(math.ceil(x)) if math.isfinite(x) else None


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
    se: float = 0.0  # the standard error of ``difference`` behind ``ci`` (Sato's variance)


def pooled_difference(cells: list[tuple[int, int, int, int]]) -> Pooled:
    """cells: (k_a, n_a, k_b, n_b) per stratum (a task, or a task x training seed). The CMH test pools the strata
    without letting an easy task's rate stand in for a hard one's; with one stratum it is Fisher's exact test."""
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
                  rate_a=ka / na, rate_b=kb / nb, n_a=na, n_b=nb, strata=len(cells), se=math.sqrt(max(var, 0.0)))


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
    return ceil_n(NormalIndPower().solve_power(effect_size=h, power=power, alpha=alpha, ratio=1.0))


def lane_entropy(counts: dict[str, int]) -> float:
    """Shannon entropy (bits) of a lane distribution: 2.0 = all four lanes equally, 0 = one lane."""
    from scipy.stats import entropy

    c = np.array([v for v in counts.values() if v > 0], dtype=float)
    return float(entropy(c, base=2)) if c.sum() > 0 else 0.0


# --- replicates (issue 42): training seeds as strata, equivalence by TOST, latency as a distribution ---------

Z95 = 1.959963984540054


@dataclass
class Equivalence:
    """Two one-sided tests (TOST) of |A - B| < margin on a difference and its standard error."""

    margin: float
    pvalue: float  # the larger of the two one-sided p-values: equivalent when below alpha
    ci90: tuple[float, float]  # the 90% interval that TOST at alpha 0.05 equals (inside +-margin <=> p < 0.05)

    def equivalent(self, alpha: float = 0.05) -> bool:
        return self.pvalue < alpha


def tost(difference: float, se: float, margin: float) -> Equivalence:
    """TOST of equivalence within +-margin for an (asymptotically normal) difference with standard error se:
    H0 difference <= -margin and H0 difference >= +margin, each rejected one-sided (Schuirmann 1987)."""
    from scipy.stats import norm

    if se <= 0:  # a point estimate with no spread: equivalent exactly when it lies inside the margin
        p = 0.0 if abs(difference) < margin else 1.0
        return Equivalence(margin, p, (difference, difference))
    p_low = float(norm.sf((difference + margin) / se))  # H0: difference <= -margin
    p_high = float(norm.cdf((difference - margin) / se))  # H0: difference >= +margin
    z90 = float(norm.ppf(0.95))
    return Equivalence(margin, max(p_low, p_high), (difference - z90 * se, difference + z90 * se))


def n_for_equivalence(p_a: float, p_b: float, margin: float, power: float = 0.8, alpha: float = 0.05) -> int | None:
    """Trials per method that a TOST at ``margin`` needs for ``power`` when the true difference is the observed
    one (normal approximation, two independent proportions); None when the observed gap is already >= margin."""
    from scipy.stats import norm

    room = margin - abs(p_a - p_b)
    if room <= 0:
        return None
    var = max(p_a * (1 - p_a) + p_b * (1 - p_b), 0.01)
    # Chow, Shao & Wang (2008) 3.2.4: n = (z_{1-alpha} + z_{1-beta/2})^2 var / (margin - |d|)^2 (d != 0 uses
    # z_{1-beta}; the conservative beta/2 covers d = 0)
    z = float(norm.ppf(1 - alpha)) + float(norm.ppf(1 - (1 - power) / 2))
    return ceil_n(z ** 2 * var / room ** 2)


@dataclass
class SeedInterval:
    """A bootstrap interval of the paired difference A - B over training seeds and trials."""

    difference: float
    ci: tuple[float, float]
    se: float  # the bootstrap standard deviation of the difference
    train_seeds: dict[str, int]  # task -> the training seeds it resampled
    resampled_seeds: bool


def seed_bootstrap(pairs: dict[tuple[str, int], list[tuple[bool, bool]]], resamples: int = 4000,
                   resample_seeds: bool = True, confidence: float = 0.95, seed: int = 0) -> SeedInterval:
    """A two-level stratified bootstrap of the mean paired difference (A succeeded) - (B succeeded).

    ``pairs``: (task, training seed) -> the (A, B) outcomes on the trial seeds both ran. Each task is a stratum
    (never resampled: the claim pools the tasks as they are); within it the training seeds are drawn with
    replacement, then the trials within each drawn network (Davison & Hinkley 1997, 2.4: resample the top
    level, then within it). ``resample_seeds=False`` draws trials only, the single-network interval; with one
    training seed per task both give the same interval. Written on numpy, not rliable's StratifiedBootstrap or
    scipy.stats.bootstrap: both resample one level (rliable: runs within tasks of a score matrix; scipy: the
    observations of each sample), and a network's trials are not independent draws across networks."""
    rng = np.random.default_rng(seed)
    tasks = sorted({t for t, _ in pairs})
    if not tasks:
        raise ValueError("no paired trials")
    diffs = {key: np.array([float(a) - float(b) for a, b in v]) for key, v in pairs.items() if len(v)}
    total, count = np.zeros(resamples), np.zeros(resamples)
    for t in tasks:
        seeds = sorted(s for tt, s in diffs if tt == t)
        picks = (rng.integers(0, len(seeds), size=(resamples, len(seeds))) if resample_seeds and len(seeds) > 1
                 else np.tile(np.arange(len(seeds)), (resamples, 1)))  # one network: nothing to draw
        for j in range(len(seeds)):
            for i, s in enumerate(seeds):  # every slot j that drew network i resamples i's trials
                rows = picks[:, j] == i
                d = diffs[(t, s)]
                draws = d[rng.integers(0, len(d), size=(int(rows.sum()), len(d)))]
                total[rows] += draws.sum(1)
                count[rows] += len(d)
    boot = total / count
    point = float(sum(d.sum() for d in diffs.values()) / sum(len(d) for d in diffs.values()))
    lo, hi = np.percentile(boot, [50 * (1 - confidence), 100 - 50 * (1 - confidence)])
    return SeedInterval(point, (float(lo), float(hi)), float(boot.std(ddof=1)),
                        {t: sum(1 for tt, _ in diffs if tt == t) for t in tasks}, resample_seeds)


# which statistic of the per-trial latency fields a claim compares: the JSONL keeps one number per trial and
# field, so a distribution over trials is a distribution of those per-trial numbers
LATENCY_STATISTICS = ("mean", "median", "p90", "p99")


def distribution(values) -> dict[str, float | int | None]:
    """Mean, median, 90th and 99th percentile (numpy's linear interpolation) of finite values, and their n."""
    v = np.asarray([x for x in values if x is not None], dtype=float)
    v = v[np.isfinite(v)]
    if not len(v):
        return {"n": 0, **{k: None for k in LATENCY_STATISTICS}}
    return {"n": int(len(v)), "mean": float(v.mean()), "median": float(np.median(v)),
            "p90": float(np.percentile(v, 90)), "p99": float(np.percentile(v, 99))}


@dataclass
class NetworksAgree:
    statistic: float | None
    pvalue: float | None
    n: int  # trial seeds every network ran
    networks: int
    successes: dict  # network -> successes on those seeds


def networks_agree(outcomes: dict) -> NetworksAgree:
    """Do several trained networks of one cell succeed equally often? Cochran's Q on the trial seeds they all ran
    (statsmodels): the training-noise test of a cell, paired by seed, so that the seeds' own difficulty (shared by
    every network) is not counted as a difference between networks. ``outcomes``: network -> {seed: success}."""
    from statsmodels.stats.contingency_tables import cochrans_q

    nets = sorted(outcomes)
    seeds = sorted(set.intersection(*(set(outcomes[k]) for k in nets))) if nets else []
    wins = {k: int(sum(bool(outcomes[k][s]) for s in seeds)) for k in nets}
    if len(nets) < 2 or not seeds:
        return NetworksAgree(None, None, len(seeds), len(nets), wins)
    table = np.array([[bool(outcomes[k][s]) for k in nets] for s in seeds], dtype=int)
    if not (table.min(axis=1) != table.max(axis=1)).any():  # no seed on which the networks differ
        return NetworksAgree(0.0, 1.0, len(seeds), len(nets), wins)
    res = cochrans_q(table)
    return NetworksAgree(float(res.statistic), float(res.pvalue), len(seeds), len(nets), wins)
