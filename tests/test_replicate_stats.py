"""Issue 42's statistics: equivalence only by TOST at a declared margin, CMH strata of task x training seed, a
bootstrap interval that resamples training seeds within each task, the n an undecided claim needs, and latency
as a distribution over the per-trial rows."""
import math

import numpy as np
import pytest
from statsmodels.stats.contingency_tables import StratifiedTable

from fardp.eval import stats
from fardp.eval.latency_stats import compare_latency, latency_table, row_latency
from fardp.eval.trial_rows import read_cell, trial_row, write_cell
from fardp.eval.verdicts import CLAIMS, Cell, _strata, judge, seed_interval
from fardp.records import Trace, TrialRecord

TASKS = ("dual_box_flip", "dual_button_press", "dual_switch_toggle")
CLAIM = next(c for c in CLAIMS if c.a == "fardp" and c.b == "implicit_rdp")
SIMILAR = next(c for c in CLAIMS if c.kind == "equivalent")  # MeanFlow ~ Consistency


def _rows(k: int, n: int, train_seed=None, offset: int = 0) -> list[dict]:
    """n trials on seeds 30000.., the successes spread over them (every `n/k`-th), one network."""
    succ = set(np.linspace(0, n - 1, k).round().astype(int)) if k else set()
    out = [{"seed": 30000 + i, "success": (i + offset) % n in succ} for i in range(n)]
    if train_seed is not None:
        for r in out:
            r["train_seed"] = train_seed
    return out


def _cells(counts: dict, a="fardp", b="implicit_rdp") -> dict:
    """counts: task -> list over training seeds of (k_a, k_b, n)."""
    cells = {}
    for t, per_seed in counts.items():
        for m, i in ((a, 0), (b, 1)):
            rows = []
            for s, c in enumerate(per_seed):
                rows += _rows(c[i], c[2], train_seed=s if len(per_seed) > 1 else None, offset=3 * i)
            cells[(m, t)] = Cell(k=sum(r["success"] for r in rows), n=len(rows), lanes={}, rows=rows)
    return cells


def test_tost_is_the_two_one_sided_tests():
    inside, outside = stats.tost(0.0, 0.02, 0.10), stats.tost(0.12, 0.02, 0.10)
    assert inside.equivalent() and inside.pvalue == pytest.approx(1 - 0.9999997133, abs=1e-6)  # z = 5
    assert not outside.equivalent() and outside.pvalue > 0.5
    lo, hi = stats.tost(0.05, 0.03, 0.10).ci90  # equivalent <=> the 90% interval lies inside the margin
    assert (lo, hi) == pytest.approx((0.05 - 1.644854 * 0.03, 0.05 + 1.644854 * 0.03), abs=1e-5)
    assert stats.tost(0.05, 0.03, 0.10).equivalent() == (-0.10 < lo and hi < 0.10)


def test_equivalent_inside_the_margin_only_when_one_is_declared():
    close = _cells({t: [(150, 152, 300)] for t in TASKS})  # 50.0% vs 50.7% on 900 paired trials
    assert judge(CLAIM, close).verdict == "undecided"  # no margin declared: today's words
    v = judge(CLAIM, close, margin=0.10)
    assert v.verdict == "equivalent" and "TOST at +-10 points" in v.detail
    assert v.line().startswith("EQUIVALENT   Table I: FA-RDP > ImplicitRDP: equivalent within +-10 points")
    # a margin tighter than the interval: still undecided, with the n a TOST there would need
    tight = judge(CLAIM, close, margin=0.02)
    assert tight.verdict == "undecided" and tight.n_needed_equivalence > 300
    # a gap of 8 points on 150 trials a method: neither significant nor inside +-10 by TOST
    gap = _cells({t: [(29, 25, 50)] for t in TASKS})
    v = judge(CLAIM, gap, margin=0.10)
    assert v.verdict == "undecided" and "CMH p=" in v.effect
    # an equivalence claim with a declared margin is supported by TOST, not by the 95% interval rule
    sim = judge(SIMILAR, _cells({t: [(150, 152, 300)] for t in TASKS}, a="meanflow", b="consistency"), margin=0.10)
    assert sim.verdict == "supported" and "TOST" in sim.detail and "interval within" not in sim.detail


def test_cmh_strata_are_task_by_training_seed_and_equal_statsmodels():
    # training seed 1 is a much better network for both methods: pooled per task the seeds' base rates mix
    counts = {"dual_box_flip": [(20, 10, 50), (45, 40, 50)], "dual_switch_toggle": [(15, 12, 40), (30, 20, 40)]}
    cells = _cells(counts)
    strata = _strata(CLAIM, cells, sorted(counts), replicated=True)
    assert strata == [(20, 50, 10, 50), (45, 50, 40, 50), (15, 40, 12, 40), (30, 40, 20, 40)]
    tables = [np.array([[ka, na - ka], [kb, nb - kb]], dtype=float) for ka, na, kb, nb in strata]
    expected = StratifiedTable(tables).test_null_odds(correction=True).pvalue
    v = judge(CLAIM, cells)
    assert f"CMH over task x training seed p={expected:.3g}" in v.effect and "4 task x training seed strata" in v.effect
    by_task = stats.pooled_difference(_strata(CLAIM, cells, sorted(counts), replicated=False)).pvalue
    assert f"{by_task:.3g}" != f"{expected:.3g}"  # stratifying by training seed is a different test
    # McNemar pairs trials on (training seed, trial seed): seed 30000 of network 0 never meets network 1's
    pr = stats.mcnemar_paired(cells[("fardp", "dual_box_flip")].outcomes(), cells[("implicit_rdp", "dual_box_flip")].outcomes())
    assert pr.n == 100 and f"box {pr.b}:{pr.c} p={pr.pvalue:.3g}" in v.detail


def test_rows_without_a_training_seed_are_training_seed_zero():
    old = Cell(k=1, n=2, rows=[{"seed": 1, "success": True}, {"seed": 2, "success": False}])
    assert old.train_seeds() == [0] and old.outcomes() == {(0, 1): True, (0, 2): False}
    mixed = Cell(k=2, n=3, rows=old.rows + [{"seed": 1, "success": True, "train_seed": 1}])
    assert mixed.train_seeds() == [0, 1] and mixed.of_seed(0) == (1, 2)


def test_the_interval_resamples_training_seeds_within_each_task():
    # three networks per task whose differences are +30, 0 and -30 points: trials alone look precise
    counts = {t: [(65, 35, 100), (50, 50, 100), (35, 65, 100)] for t in TASKS[:2]}
    cells = _cells(counts)
    pairs = {}
    for t in counts:
        oa, ob = cells[("fardp", t)].outcomes(), cells[("implicit_rdp", t)].outcomes()
        for key in sorted(oa):
            pairs.setdefault((t, key[0]), []).append((oa[key], ob[key]))
    seeds = stats.seed_bootstrap(pairs)
    trials = stats.seed_bootstrap(pairs, resample_seeds=False)
    assert seeds.difference == pytest.approx(0.0, abs=1e-9) == trials.difference
    assert seeds.train_seeds == {t: 3 for t in counts}
    width = lambda i: i.ci[1] - i.ci[0]  # noqa: E731
    assert width(seeds) > 2.5 * width(trials)  # the networks' spread is in it
    # one network per task: resampling seeds has nothing to draw, so it is the trial bootstrap exactly
    one = {k: v for k, v in pairs.items() if k[1] == 0}
    assert stats.seed_bootstrap(one).ci == stats.seed_bootstrap(one, resample_seeds=False).ci
    # and a claim over replicates reports it, the TOST using its (wider) spread
    v = judge(CLAIM, cells, margin=0.10)
    boot = seed_interval(CLAIM, cells, sorted(counts))
    assert f"over training seeds (bootstrap of networks within each task, then trials) +0.0 [{100 * boot.ci[0]:+.1f}" in v.effect
    assert v.verdict == "undecided"  # trials alone would call +-10 equivalent; the networks' spread does not
    assert (v.seed_difference, v.seed_ci) == (boot.difference, boot.ci)  # the numbers tables show
    assert v.difference == pytest.approx(0.0, abs=1e-9)
    assert v.ci[1] - v.ci[0] < v.seed_ci[1] - v.seed_ci[0]
    assert stats.tost(0.0, stats.pooled_difference(_strata(CLAIM, cells, sorted(counts), True)).se, 0.10).equivalent()


def test_an_undecided_claim_says_the_n_per_cell_it_would_need():
    cells = _cells({t: [(52, 48, 100)] for t in TASKS})
    v = judge(CLAIM, cells, margin=0.10)
    assert v.verdict == "undecided"
    assert v.n_needed == math.ceil(stats.n_for_power(0.52, 0.48) / 3)
    assert v.n_needed_equivalence == math.ceil(stats.n_for_equivalence(0.52, 0.48, 0.10) / 3)
    assert f"80% power needs ~{v.n_needed} trials per cell" in v.line()
    assert f"TOST at +-10 points needs ~{v.n_needed_equivalence} trials per cell" in v.line()
    assert stats.n_for_equivalence(0.5, 0.5, 0.10) < stats.n_for_equivalence(0.55, 0.5, 0.10)
    assert stats.n_for_equivalence(0.62, 0.5, 0.10) is None  # the observed gap is beyond the margin


def test_latency_distribution_from_a_hand_made_jsonl(tmp_path):
    medians = [5.0, 6.0, 7.0, 8.0, 50.0]
    rows = [{"seed": 30000 + i, "success": True, "latency_charged_median_ms": m, "latency_charged_mean_ms": 2 * m,
             "latency_charged_p90_ms": 3 * m, "latency_charged_p99_ms": 4 * m, "compute_charged_s": m / 10}
            for i, m in enumerate(medians)]
    rows.append({"seed": 30009, "success": False, "latency_charged_median_ms": 9.0})  # an older row: median only
    _, back = read_cell(write_cell(tmp_path / "fardp.jsonl", {"task": "dual_box_flip"}, rows))
    d = row_latency(back)
    med = d["latency_charged_median_ms"]
    assert med["n"] == 6 and med["mean"] == pytest.approx(85 / 6) and med["median"] == pytest.approx(7.5)
    assert med["p90"] == pytest.approx(29.5) and med["p99"] == pytest.approx(47.95)  # linear between 9 and 50
    assert d["latency_charged_mean_ms"]["n"] == 5 and d["latency_charged_mean_ms"]["mean"] == pytest.approx(30.4)
    assert d["compute_charged_s"]["median"] == pytest.approx(0.7)
    other = [{"latency_charged_median_ms": 20.0}, {"latency_charged_median_ms": 30.0}]
    c = compare_latency(back, other, "median")
    assert (c.a, c.b) == (7.5, 25.0) and c.text() == "median of latency_charged_median_ms: 7.5 vs 25.0 (0.30x)"
    assert compare_latency(back, other, "mean").ratio == pytest.approx((85 / 6) / 25)
    assert compare_latency(back, other, "p90", field="compute_charged_s").a is not None
    assert "unavailable" in compare_latency(other, other, "mean", field="latency_charged_p99_ms").text()
    with pytest.raises(ValueError, match="statistic"):
        compare_latency(back, other, "max")


def test_a_trial_row_keeps_its_charged_calls_mean_tail_and_compute():
    lat = np.array([0.005] * 8 + [0.050, 0.060])  # eight cheap calls and two slow ticks
    rec = TrialRecord(task="dual_box_flip", method="fardp", outcome="success", seed=1,
                      traces={"latency_s": Trace(np.arange(10) * 0.1, lat)})
    row = trial_row(rec)
    assert row["latency_charged_median_ms"] == pytest.approx(5.0)
    assert row["latency_charged_mean_ms"] == pytest.approx(15.0)
    assert row["latency_charged_p90_ms"] == pytest.approx(51.0) and row["latency_charged_p99_ms"] == pytest.approx(59.1)
    assert row["compute_charged_s"] == pytest.approx(0.15)


def test_networks_agree_is_cochrans_q_on_the_seeds_all_networks_ran():
    """Three networks of one cell on the same seeds: equal rates agree; one network that fails where the others
    succeed is a training-noise difference (statsmodels' Cochran's Q); seeds only some networks ran are left out."""
    from statsmodels.stats.contingency_tables import cochrans_q

    rng = np.random.default_rng(0)
    base = {s: bool(rng.random() < 0.5) for s in range(100)}
    same = stats.networks_agree({0: base, 1: dict(base), 2: dict(base)})
    assert (same.pvalue, same.n, same.networks) == (1.0, 100, 3)
    worse = {s: ok and s % 2 == 0 for s, ok in base.items()}  # loses every odd seed the others win
    apart = stats.networks_agree({0: base, 1: dict(base), 2: {**worse, 1000: True}})
    table = np.array([[base[s], base[s], worse[s]] for s in range(100)], dtype=int)
    assert apart.n == 100 and apart.pvalue == pytest.approx(cochrans_q(table).pvalue) and apart.pvalue < 1e-6
    assert apart.successes == {0: sum(base.values()), 1: sum(base.values()), 2: sum(worse.values())}
    assert stats.networks_agree({0: base}).pvalue is None  # one network: nothing to compare


def test_the_latency_table_gives_each_statistic_over_trials_and_its_ratio_to_the_reference():
    """Mean of the trials' mean step, median of their median and of their p90 and p99, mean compute per trial;
    the reference row has no ratio, a cheaper row a ratio above 1, a trial without the field is not counted."""
    def trial(mean, median, p90, p99, compute):
        return {"latency_charged_mean_ms": mean, "latency_charged_median_ms": median, "latency_charged_p90_ms": p90,
                "latency_charged_p99_ms": p99, "compute_charged_s": compute}

    rows = {"fardp": [trial(10, 5, 40, 100, 1.0), trial(30, 7, 50, 120, 3.0), trial(None, 9, 60, 140, None)],
            "implicit_rdp": [trial(50, 50, 60, 64, 4.0)]}
    fardp, ref = (line for line in latency_table(rows, "Charged latency") if line.startswith("| FA-RDP") or
                  line.startswith("| ImplicitRDP |"))
    assert fardp == "| FA-RDP (Ours) | 3 | 20 (2.5×) | 7 (7.1×) | 50 (1.2×) | 120 (0.5×) | 2 (2.0×) |"
    assert ref == "| ImplicitRDP | 1 | 50 | 50 | 60 | 64 | 4 |"
