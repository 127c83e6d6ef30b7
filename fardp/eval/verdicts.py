"""A verdict on each claim of the paper from a table's cells: supported, contradicted or undecided, with the
effect, its 95% interval and the p-value, and for an undecided claim the n per cell that would give 80% power
at the observed rates (docs/protocol.md, "What counts as decided").

A cell is one method on one task: k/n, its lanes, and (protocol v2) its per-trial rows. Comparisons of success
pool the tasks with Cochran-Mantel-Haenszel and add McNemar's exact test per task where the two cells ran the
same seeds. A file without per-trial rows (protocol v1) still gets the pooled tests; its paired tests and the
sigma claim are marked unavailable.

Replicates (issue 42): a trial row may name its network's training seed (``train_seed``; a row without one is
training seed 0, the re-test's network). Where a claim's cells hold several training seeds, the CMH strata are
task x training seed, McNemar pairs trials on (training seed, trial seed), and the effect adds a bootstrap
interval that resamples training seeds within each task, then trials (:func:`stats.seed_bootstrap`).

Equivalence: only with a margin declared before the run (a campaign spec's ``equivalence_margin``) does a claim
get "equivalent within +-M points", and only by TOST at that margin; without one the verdicts are as they were
(supported / contradicted / undecided, and the paper's "MeanFlow ~ Consistency" judged by its interval inside
``EQUIVALENCE_MARGIN``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fardp.eval import stats
from fardp.eval.tables import short_label

ALPHA = 0.05
EQUIVALENCE_MARGIN = 0.10  # "MeanFlow ~ Consistency": the pooled difference is within +-10 points


@dataclass
class Cell:
    k: int
    n: int
    lanes: dict[str, int] = field(default_factory=dict)
    rows: list[dict] | None = None  # per-trial rows (protocol v2), None when only k/n was kept

    def outcomes(self) -> dict[tuple[int, int], bool] | None:
        """(training seed, trial seed) -> success; None without per-trial rows."""
        return None if self.rows is None else {(train_seed(r), int(r["seed"])): bool(r["success"]) for r in self.rows}

    def train_seeds(self) -> list[int]:
        """The training seeds of the networks behind the cell's rows ([0] without rows: one network)."""
        return sorted({train_seed(r) for r in self.rows}) if self.rows else [0]

    def of_seed(self, seed: int) -> tuple[int, int]:
        """(k, n) of one training seed's trials."""
        mine = [r for r in self.rows or [] if train_seed(r) == seed]
        return sum(bool(r["success"]) for r in mine), len(mine)


def train_seed(row: dict) -> int:
    """A trial row's training seed; rows from before replicates name none and ran training seed 0."""
    s = row.get("train_seed")
    return 0 if s is None else int(s)


@dataclass(frozen=True)
class Claim:
    name: str
    kind: str  # "greater" (a > b), "equivalent" (a ~ b), "fewer_lanes" (a covers fewer than b), "sigma"
    a: str
    b: str | None = None
    short: str = ""  # how a sentence names it (the README's list of verdicts); default: the name


CLAIMS = (
    Claim("Table I: FA-RDP > ImplicitRDP", "greater", "fardp", "implicit_rdp", "the headline FA-RDP > ImplicitRDP"),
    Claim("Table I: ImplicitRDP > RDP", "greater", "implicit_rdp", "rdp", "ImplicitRDP > RDP"),
    Claim("Table I: RDP > Regression", "greater", "rdp", "regression", "RDP > Regression"),
    Claim("Table I: Regression > DP", "greater", "regression", "dp", "Regression > DP"),
    Claim("Table II: FA-RDP > HF-distilled alone", "greater", "fardp", "hf_distilled",
          "Table II's switching gain"),
    Claim("Table III: HF-distilled alone > HF alone", "greater", "hf_distilled", "hf_alone",
          "Table III's distillation gain"),
    Claim("Table III: HF alone > MeanFlow", "greater", "hf_alone", "meanflow", "HF alone > MeanFlow"),
    Claim("Table III: MeanFlow ~ Consistency", "equivalent", "meanflow", "consistency", "MeanFlow ~ Consistency"),
    Claim("Fig. 8: HF-distilled alone covers fewer lanes than FA-RDP", "fewer_lanes", "hf_distilled", "fardp",
          "Fig. 8's lane collapse"),
    Claim("Fig. 9: FA-RDP's sigma is lower before contact than in contact", "sigma", "fardp",
          short="Fig. 9's σ low before contact"),
)
ABLATIONS = (  # not the paper's claims, but what its argument needs (issue 20): printed after them
    Claim("Ablation: ImplicitRDP > wrench-blind (force input matters)", "greater", "implicit_rdp", "wrench_blind"),
    Claim("Ablation: FA-RDP (Min-SNR) vs FA-RDP (Eq. 3 loss)", "greater", "fardp", "fardp_eq3"),
)


@dataclass
class Verdict:
    claim: Claim
    verdict: str  # supported | contradicted | equivalent (within +-margin, by TOST) | undecided | no data
    effect: str = ""
    detail: str = ""
    n_needed: int | None = None  # trials per cell for 80% power of the difference test
    margin: float | None = None  # the declared equivalence margin the verdict was judged at, if any
    n_needed_equivalence: int | None = None  # trials per cell for 80% power of TOST at ``margin``
    # a success claim's numbers, for tables that show them (the text above holds them too): the pooled (CMH)
    # difference A - B (a fraction) and its 95% interval; with replicates, the bootstrap's own estimate (the mean
    # paired difference on the seeds both ran) and its interval over training seeds: each interval with its centre
    difference: float | None = None
    ci: tuple[float, float] | None = None
    seed_difference: float | None = None
    seed_ci: tuple[float, float] | None = None

    def line(self) -> str:
        head = f"{self.verdict.upper():<12} {self.claim.name}"
        if self.verdict == "equivalent":
            head += f": equivalent within +-{100 * self.margin:.0f} points (TOST), so not greater"
        parts = [p for p in (self.effect, self.detail) if p]
        if self.verdict == "undecided":
            if self.claim.kind != "equivalent" or self.margin is None:
                parts.append(f"80% power needs ~{self.n_needed} trials per cell" if self.n_needed
                             else "no n decides it at the observed rates (equal)")
            if self.margin is not None:
                parts.append(f"TOST at +-{100 * self.margin:.0f} points needs ~{self.n_needed_equivalence} trials "
                             "per cell" if self.n_needed_equivalence else
                             f"no n shows equivalence within +-{100 * self.margin:.0f} points at the observed rates")
        return head + ("\n             " + "; ".join(parts) if parts else "")


def _pct(x: float) -> str:
    return f"{100 * x:+.1f}"


def _tasks(cells: dict, a: str, b: str | None) -> list[str]:
    ta = {t for (m, t) in cells if m == a}
    return sorted(ta if b is None else ta & {t for (m, t) in cells if m == b})


def judge(claim: Claim, cells: dict[tuple[str, str], Cell], margin: float | None = None) -> Verdict:
    """The verdict of one claim; ``margin`` is the equivalence margin declared before the run (None: none)."""
    tasks = _tasks(cells, claim.a, claim.b)
    if not tasks:
        missing = [m for m in (claim.a, claim.b) if m and not any(k[0] == m for k in cells)]
        return Verdict(claim, "no data", detail=f"no cells of {', '.join(missing) or 'both on a shared task'}")
    if claim.kind in ("greater", "equivalent"):
        return _success(claim, cells, tasks, margin)
    if claim.kind == "fewer_lanes":
        return _lanes(claim, cells, tasks)
    return _sigma(claim, cells, tasks)


def _paired_detail(claim: Claim, cells, tasks) -> str:
    out = []
    for t in tasks:
        oa, ob = cells[(claim.a, t)].outcomes(), cells[(claim.b, t)].outcomes()
        if oa is None or ob is None:
            return "McNemar: unavailable (no per-trial results in this file)"
        pr = stats.mcnemar_paired(oa, ob)
        out.append(f"{t.split('_')[1]} {pr.b}:{pr.c} p={pr.pvalue:.3g}" if pr else f"{t} no shared seeds")
    return "McNemar (only A : only B) " + ", ".join(out)


def _replicated(claim: Claim, cells, tasks) -> bool:
    return any(len(cells[(m, t)].train_seeds()) > 1 for m in (claim.a, claim.b) for t in tasks)


def _strata(claim: Claim, cells, tasks, replicated: bool) -> list[tuple[int, int, int, int]]:
    """(k_a, n_a, k_b, n_b) per task, or per task x training seed (the seeds both cells ran) with replicates."""
    if not replicated:
        return [(cells[(claim.a, t)].k, cells[(claim.a, t)].n, cells[(claim.b, t)].k, cells[(claim.b, t)].n)
                for t in tasks]
    out = []
    for t in tasks:
        ca, cb = cells[(claim.a, t)], cells[(claim.b, t)]
        for seed in sorted(set(ca.train_seeds()) & set(cb.train_seeds())):
            out.append((*ca.of_seed(seed), *cb.of_seed(seed)))
    return out


def seed_interval(claim: Claim, cells, tasks) -> stats.SeedInterval | None:
    """The bootstrap interval over training seeds of the paired difference; None without per-trial rows."""
    pairs = {}
    for t in tasks:
        oa, ob = cells[(claim.a, t)].outcomes(), cells[(claim.b, t)].outcomes()
        if oa is None or ob is None:
            return None
        for key in sorted(set(oa) & set(ob)):
            pairs.setdefault((t, key[0]), []).append((oa[key], ob[key]))
    return stats.seed_bootstrap(pairs) if pairs else None


def _success(claim: Claim, cells, tasks, margin: float | None = None) -> Verdict:
    replicated = _replicated(claim, cells, tasks)
    pooled = stats.pooled_difference(_strata(claim, cells, tasks, replicated))
    lo, hi = pooled.ci
    test = ("CMH over task x training seed" if replicated else "CMH") if pooled.strata > 1 else "Fisher"
    where = f"{pooled.strata} task x training seed strata" if replicated else f"{pooled.strata} task(s)"
    effect = (f"{short_label(claim.a)} {100 * pooled.rate_a:.1f}% vs {short_label(claim.b)} "
              f"{100 * pooled.rate_b:.1f}% (n {pooled.n_a}/{pooled.n_b}, {where}); difference "
              f"{_pct(pooled.difference)} points [{100 * lo:+.1f}, {100 * hi:+.1f}], {test} p={pooled.pvalue:.3g}")
    se = pooled.se
    numbers = {"difference": pooled.difference, "ci": (lo, hi)}
    if replicated:
        boot = seed_interval(claim, cells, tasks)
        if boot is not None:
            numbers["seed_difference"], numbers["seed_ci"] = boot.difference, boot.ci
            effect += (f"; over training seeds (bootstrap of networks within each task, then trials) "
                       f"{_pct(boot.difference)} [{100 * boot.ci[0]:+.1f}, {100 * boot.ci[1]:+.1f}]")
            se = max(se, boot.se)  # training noise can only widen what the trials alone say
    detail = _paired_detail(claim, cells, tasks)
    per_cell = lambda n: None if n is None else stats.ceil_n(n / pooled.strata)  # noqa: E731
    n_eq = None if margin is None else per_cell(stats.n_for_equivalence(pooled.rate_a, pooled.rate_b, margin))
    if margin is not None:
        eq = stats.tost(pooled.difference, se, margin)
        tost_text = (f"TOST at +-{100 * margin:.0f} points p={eq.pvalue:.3g} (90% interval "
                     f"[{100 * eq.ci90[0]:+.1f}, {100 * eq.ci90[1]:+.1f}])")
        detail = detail + "; " + tost_text if detail else tost_text
    if claim.kind == "greater":
        if pooled.pvalue < ALPHA:
            return Verdict(claim, "supported" if pooled.difference > 0 else "contradicted", effect, detail,
                           margin=margin, **numbers)
        if margin is not None and eq.equivalent(ALPHA):
            return Verdict(claim, "equivalent", effect, detail, margin=margin, **numbers)
        return Verdict(claim, "undecided", effect, detail, per_cell(stats.n_for_power(pooled.rate_a, pooled.rate_b)),
                       margin=margin, n_needed_equivalence=n_eq, **numbers)
    if margin is not None:  # an equivalence claim with a declared margin: TOST decides it
        if eq.equivalent(ALPHA):
            return Verdict(claim, "supported", effect, detail, margin=margin, **numbers)
        if pooled.pvalue < ALPHA:
            return Verdict(claim, "contradicted", effect, detail, margin=margin, **numbers)
        return Verdict(claim, "undecided", effect, detail, margin=margin, n_needed_equivalence=n_eq, **numbers)
    # equivalence without a declared margin (the single-network tables): decided only when the interval says so
    if -EQUIVALENCE_MARGIN < lo and hi < EQUIVALENCE_MARGIN:
        return Verdict(claim, "supported", effect, detail + f"; interval within +-{100 * EQUIVALENCE_MARGIN:.0f} points",
                       **numbers)
    if pooled.pvalue < ALPHA:
        return Verdict(claim, "contradicted", effect, detail, **numbers)
    room = EQUIVALENCE_MARGIN - abs(pooled.difference)
    var = pooled.rate_a * (1 - pooled.rate_a) + pooled.rate_b * (1 - pooled.rate_b)
    n = None if room <= 0 else stats.ceil_n((1.959963984540054 ** 2) * max(var, 0.01) / room ** 2)
    return Verdict(claim, "undecided", effect, detail, per_cell(n), **numbers)


def _lane_counts(cells, method: str, tasks) -> dict[str, int]:
    total: dict[str, int] = {}
    for t in tasks:
        for lane, c in cells[(method, t)].lanes.items():
            total[lane] = total.get(lane, 0) + int(c)
    return total


def _lanes(claim: Claim, cells, tasks) -> Verdict:
    from scipy.stats import chi2_contingency

    ca, cb = _lane_counts(cells, claim.a, tasks), _lane_counts(cells, claim.b, tasks)
    lanes = sorted(set(ca) | set(cb))
    table = np.array([[ca.get(x, 0) for x in lanes], [cb.get(x, 0) for x in lanes]], dtype=float)
    table = table[:, table.sum(0) > 0]
    cover = {m: np.mean([sum(v > 0 for v in cells[(m, t)].lanes.values()) for t in tasks]) for m in (claim.a, claim.b)}
    ha, hb = stats.lane_entropy(ca), stats.lane_entropy(cb)
    rng = np.random.default_rng(0)  # a seeded bootstrap of the entropy difference: reproducible intervals
    boot = [stats.lane_entropy(dict(enumerate(rng.multinomial(int(table[1].sum()), table[1] / table[1].sum()))))
            - stats.lane_entropy(dict(enumerate(rng.multinomial(int(table[0].sum()), table[0] / table[0].sum()))))
            for _ in range(2000)] if table.sum(1).min() > 0 else [0.0]
    lo, hi = np.percentile(boot, [2.5, 97.5])
    p = 1.0 if table.shape[1] < 2 or table.sum(1).min() == 0 else float(chi2_contingency(table).pvalue)
    effect = (f"lane entropy {short_label(claim.a)} {ha:.2f} bits vs {short_label(claim.b)} {hb:.2f} bits "
              f"(difference {hb - ha:+.2f} [{lo:+.2f}, {hi:+.2f}]); lanes covered per task {cover[claim.a]:.1f} vs "
              f"{cover[claim.b]:.1f}; chi-square p={p:.3g}")
    if p < ALPHA:
        return Verdict(claim, "supported" if ha < hb else "contradicted", effect)
    n = _n_for_lane_test(table)
    return Verdict(claim, "undecided", effect, n_needed=None if n is None else stats.ceil_n(n / 2 / len(tasks)))


def _n_for_lane_test(table: np.ndarray) -> int | None:
    """Total trials with a lane that a chi-square homogeneity test needs for 80% power (Cohen's w)."""
    from statsmodels.stats.power import GofChisquarePower

    n = table.sum()
    if n == 0 or table.shape[1] < 2:
        return None
    expected = table.sum(1, keepdims=True) * table.sum(0, keepdims=True) / n
    w = math.sqrt(float((((table - expected) ** 2) / np.maximum(expected, 1e-12)).sum() / n))
    if w < 1e-6:
        return None
    return stats.ceil_n(GofChisquarePower().solve_power(effect_size=w, nobs=None, alpha=ALPHA, power=0.8,
                                                         n_bins=table.shape[1]))


def _sigma(claim: Claim, cells, tasks) -> Verdict:
    from scipy.stats import wilcoxon

    if any(cells[(claim.a, t)].rows is None for t in tasks):
        return Verdict(claim, "no data", detail="no per-trial sigma in this file (protocol v1 keeps k/n only)")
    diffs, per_task = [], []
    for t in tasks:
        d = [r["sigma_in_contact_mean"] - r["sigma_pre_contact_mean"] for r in cells[(claim.a, t)].rows
             if r.get("sigma_in_contact_mean") is not None and r.get("sigma_pre_contact_mean") is not None]
        diffs += d
        if d:
            per_task.append(f"{t.split('_')[1]} median {np.median(d):+.2f} (n {len(d)})")
    if len(diffs) < 2:
        return Verdict(claim, "no data", detail="fewer than two trials with sigma both before and in contact")
    d = np.asarray(diffs)
    rng = np.random.default_rng(0)
    boot = np.median(rng.choice(d, size=(2000, len(d))), axis=1)
    lo, hi = np.percentile(boot, [2.5, 97.5])
    p = float(wilcoxon(d).pvalue) if np.any(d != 0) else 1.0
    effect = (f"sigma in contact minus before contact: median {np.median(d):+.2f} [{lo:+.2f}, {hi:+.2f}] over "
              f"{len(d)} trials; Wilcoxon signed-rank p={p:.3g}")
    if p < ALPHA:
        return Verdict(claim, "supported" if np.median(d) > 0 else "contradicted", effect, "; ".join(per_task))
    from statsmodels.stats.power import TTestPower

    es = abs(d.mean()) / d.std(ddof=1) if d.std(ddof=1) > 0 else 0.0
    n = stats.ceil_n(TTestPower().solve_power(effect_size=es, power=0.8, alpha=ALPHA)) if es > 1e-6 else None
    return Verdict(claim, "undecided", effect, "; ".join(per_task),
                   None if n is None else stats.ceil_n(n / len(tasks)))


def verdicts(cells: dict[tuple[str, str], Cell], claims=CLAIMS + ABLATIONS,
             margin: float | None = None) -> list[Verdict]:
    return [judge(c, cells, margin) for c in claims]
