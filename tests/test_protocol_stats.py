"""Protocol v2's statistics come from scipy/statsmodels and decide claims the way docs/protocol.md says:
supported or contradicted only at p < 0.05, undecided otherwise with the n that would decide it."""
import numpy as np
import pytest

from fardp.eval import stats
from fardp.eval.verdicts import CLAIMS, Cell, judge


def test_wilson_matches_the_textbook_interval():
    lo, hi = stats.wilson(15, 20)  # Wilson 95% for 15/20: 0.531 - 0.888
    assert lo == pytest.approx(0.5313, abs=1e-4) and hi == pytest.approx(0.8881, abs=1e-4)
    assert stats.wilson(0, 0) == (0.0, 1.0)
    assert stats.wilson(0, 20)[0] == 0.0 and stats.wilson(20, 20)[1] == pytest.approx(1.0)


def test_mcnemar_uses_only_the_discordant_seeds():
    a = {s: True for s in range(30)}
    b = {s: s >= 10 for s in range(30)}  # B fails 10 seeds that A passes, never the other way round
    pr = stats.mcnemar_paired(a, b)
    assert (pr.n, pr.b, pr.c) == (30, 10, 0)
    assert pr.pvalue == pytest.approx(2 * 0.5 ** 10)  # exact binomial, two-sided
    assert stats.mcnemar_paired(a, {100: True}) is None  # no shared seed: no paired test
    same = stats.mcnemar_paired(a, a)
    assert same.pvalue == 1.0 and same.difference == 0.0


def test_cmh_pools_tasks_without_letting_rates_of_easy_tasks_leak():
    # A beats B by 20 points on each of two tasks of very different difficulty
    cells = [(90, 100, 70, 100), (30, 100, 10, 100)]
    pooled = stats.pooled_difference(cells)
    assert pooled.difference == pytest.approx(0.20) and pooled.strata == 2
    assert pooled.pvalue < 1e-4 and pooled.ci[0] > 0.1
    one = stats.pooled_difference([(15, 20, 13, 20)])  # one task: Fisher's exact test
    assert one.pvalue == pytest.approx(stats.fisher_exact(15, 20, 13, 20))


def test_n_for_power_grows_as_the_gap_shrinks():
    big, small = stats.n_for_power(0.8, 0.5), stats.n_for_power(0.55, 0.5)
    assert 30 < big < 50 and small > 1000
    assert stats.n_for_power(0.4, 0.4) is None


def _cells(rates_a, rates_b, n=100, a="fardp", b="implicit_rdp", paired=True):
    out = {}
    for t, (pa, pb) in zip(("dual_box_flip", "dual_button_press", "dual_switch_toggle"), zip(rates_a, rates_b)):
        for m, p in ((a, pa), (b, pb)):
            k = int(round(p * n))
            rows = [{"seed": 30000 + i, "success": i < k} for i in range(n)] if paired else None
            out[(m, t)] = Cell(k=k, n=n, lanes={"right": k}, rows=rows)
    return out


CLAIM = next(c for c in CLAIMS if c.a == "fardp" and c.b == "implicit_rdp")


def test_a_clear_win_is_supported_and_a_clear_loss_contradicted():
    v = judge(CLAIM, _cells((0.8, 0.7, 0.9), (0.4, 0.3, 0.5)))
    assert v.verdict == "supported" and "McNemar" in v.detail and "CMH" in v.effect
    v = judge(CLAIM, _cells((0.4, 0.3, 0.5), (0.8, 0.7, 0.9)))
    assert v.verdict == "contradicted"


def test_a_tie_is_undecided_and_says_what_n_would_decide_it():
    v = judge(CLAIM, _cells((0.45, 0.5, 0.55), (0.42, 0.5, 0.5), n=20, paired=False))
    assert v.verdict == "undecided" and v.n_needed and v.n_needed > 100
    assert "unavailable" in v.detail  # k/n only: no paired test
    assert "80% power needs" in v.line()


def test_the_sigma_claim_is_read_off_the_per_trial_rows():
    claim = next(c for c in CLAIMS if c.kind == "sigma")
    rng = np.random.default_rng(0)
    rows = [{"seed": i, "success": True, "sigma_pre_contact_mean": float(1 + rng.random()),
             "sigma_in_contact_mean": float(4 + rng.random())} for i in range(30)]
    assert judge(claim, {("fardp", "dual_switch_toggle"): Cell(30, 30, {}, rows)}).verdict == "supported"
    flipped = [dict(r, sigma_pre_contact_mean=r["sigma_in_contact_mean"], sigma_in_contact_mean=r["sigma_pre_contact_mean"])
               for r in rows]
    assert judge(claim, {("fardp", "dual_switch_toggle"): Cell(30, 30, {}, flipped)}).verdict == "contradicted"
    assert judge(claim, {("fardp", "dual_switch_toggle"): Cell(30, 30, {})}).verdict == "no data"


def test_lane_collapse_is_supported_when_one_method_keeps_to_one_lane():
    claim = next(c for c in CLAIMS if c.kind == "fewer_lanes")
    cells = {("hf_distilled", "dual_switch_toggle"): Cell(60, 100, {"right": 90, "left": 2}),
             ("fardp", "dual_switch_toggle"): Cell(60, 100, {"right": 25, "middle_right": 25, "middle_left": 25, "left": 25})}
    v = judge(claim, cells)
    assert v.verdict == "supported" and "entropy" in v.effect


def test_the_n_a_claim_would_need_is_unknown_not_an_error_where_the_power_solver_gives_nan():
    """statsmodels' power solvers return NaN for equal or empty rates; int(NaN) gave GET /results/verdicts a 500
    (found by the schema fuzz test)."""
    from fardp.eval.stats import ceil_n

    assert ceil_n(float("nan")) is None and ceil_n(float("inf")) is None
    assert ceil_n(2.1) == 3 and ceil_n(4.0) == 4
