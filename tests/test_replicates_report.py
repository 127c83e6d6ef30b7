"""docs/replicates.md's replicates block is what the committed cells give: benchmarks/replicates_report.py imports them
(the re-test's seed-0 final cells among them) into a throwaway lab, which checks each against
campaigns/replicates_v1.yaml, and formats its state; stale, the test fails."""
from pathlib import Path

import pytest

from benchmarks import replicates_report

DOC = Path(__file__).resolve().parent.parent / "docs" / "replicates.md"


@pytest.fixture(scope="module")
def state():
    return replicates_report.campaign_state()


def test_the_docs_replicates_block_is_regenerated_from_the_committed_cells(state):
    assert replicates_report.current_block(DOC) == replicates_report.report(state)


def test_the_block_counts_the_cells_the_spec_names_and_waits_for_all_before_any_verdict(state):
    cells = state["status"]["cells"]
    assert len(cells) == 5 * 3 * 3 * 2  # rows x tasks x training seeds x blocks
    # seed 0 of the rows on a committed network of the re-test is that network; RDP's was not kept, it is retrained
    assert set(state["shared"]) == {"fardp", "hf_alone", "hf_distilled", "implicit_rdp"}
    done = [c for c in cells if c["state"] == "done"]
    assert len(done) >= 4 * 3  # the re-test's seed-0 final cells of FA-RDP, HF alone, HF-distilled, ImplicitRDP
    block = replicates_report.report(state)
    assert f"**{len(done)} of {len(cells)} cells in**" in block
    if len(done) < len(cells):
        assert "Verdicts: none yet" in block and "Verdicts, final block" not in block


def _verdict(claim, word, difference=None, seed_ci=None, **more):
    """A verdict as the lab's JSON gives it; the bootstrap's estimate sits 0.5 points off the pooled one."""
    more.setdefault("kind", "greater")
    return {"claim": claim, "verdict": word, "difference": difference,
            "ci": None if difference is None else [difference - 0.2, difference + 0.2],
            "seed_difference": None if seed_ci is None else difference + 0.005, "seed_ci": seed_ci, "margin": 0.1,
            **more}


RETEST = {"block": "final", "verdicts": [
    {"claim": "Table I: FA-RDP > ImplicitRDP", "verdict": "undecided"},
    {"claim": "Table I: ImplicitRDP > RDP", "verdict": "supported"},
    {"claim": "Table I: Regression > DP", "verdict": "supported"}]}
BLOCKS = [{"block": "final", "verdicts": [
    _verdict("Table I: FA-RDP > ImplicitRDP", "undecided", -0.023, [-0.1, 0.053], n_needed=2400),
    _verdict("Table I: ImplicitRDP > RDP", "supported", 0.2, [0.1, 0.3]),
    _verdict("Table I: Regression > DP", "no data")]},
    {"block": "confirmation", "verdicts": [
        _verdict("Table I: FA-RDP > ImplicitRDP", "contradicted", -0.093, [-0.171, -0.016]),
        _verdict("Table I: ImplicitRDP > RDP", "equivalent", 0.01),
        _verdict("Table I: Regression > DP", "no data")]}]


def test_a_claim_whose_verdict_changed_since_the_single_network_retest_says_so_on_its_line():
    """Word, difference and its interval over training seeds per block (the trials' interval where a claim has
    no seed interval), the re-test's word, and the change named; rows the replicates do not run are not listed."""
    lines = replicates_report.claims_table(RETEST, BLOCKS)
    assert lines[2] == ("| claim | re-test: one network, final block | three networks, final block | difference, "
                        "final | three networks, confirmation block | difference, confirmation | changed |")
    assert ("| Table I: FA-RDP > ImplicitRDP | undecided | undecided (~2400 trials per cell to decide) | "
            "-1.8 [-10.0, +5.3] | contradicted | -8.8 [-17.1, -1.6] | confirmation: undecided → contradicted |") in lines
    assert ("| Table I: ImplicitRDP > RDP | supported | supported | +20.5 [+10.0, +30.0] | equivalent within ±10 "
            "points | +1.0 [-19.0, +21.0] (trials) | confirmation: supported → equivalent |") in lines
    assert not any("Regression > DP" in x for x in lines)
    # an undecided equivalence claim gives the n its TOST would need
    eq = _verdict("Table III: MeanFlow ~ Consistency", "undecided", 0.02, kind="equivalent", n_needed_equivalence=900)
    assert replicates_report._word(eq) == "undecided (~900 trials per cell to decide)"


def test_results_md_gets_each_claims_word_and_interval_and_the_speed_by_its_named_statistics(state):
    """Once every cell is in, docs/results.md's block is the claims table and the speed claim in three named
    statistics; before, it counts the cells and gives no verdict."""
    whole = {**state, "status": {"cells": [{**c, "state": "done"} for c in state["status"]["cells"]]},
             "retest_verdicts": RETEST, "verdicts": BLOCKS}
    block = replicates_report.claims_block(whole)
    assert "| Table I: FA-RDP > ImplicitRDP | undecided |" in block and "no verdict" not in block
    speed = next(x for x in block.splitlines() if x.startswith("Speed"))
    assert "by the median of the trials' median steps" in speed and "by the mean of their mean steps" in speed
    assert "90th-percentile" in speed and "× less" in speed
    # the lab's verdicts carry the numbers the table shows (here on the cells in so far)
    real = {v["claim"]: v for v in state["verdicts"][0]["verdicts"]}["Table I: ImplicitRDP > RDP"]
    assert real["difference"] is not None and len(real["ci"]) == 2 and len(real["seed_ci"]) == 2
    assert real["seed_ci"][0] <= real["seed_difference"] <= real["seed_ci"][1]  # each interval with its centre
    assert replicates_report._interval(real).count("[") == 1
    partial = replicates_report.claims_block(state)
    done = sum(c["state"] == "done" for c in state["status"]["cells"])
    if done < len(state["status"]["cells"]):
        assert f"**{done} of 90 cells in**; no verdict until every cell is in" in partial and "| claim |" not in partial


def test_the_readmes_claims_are_regenerated_from_the_committed_cells(state):
    """The README lists the paper's claims under the verdict words the lab gives (tests/test_readme_verdicts.py:
    what that list says in each case)."""
    readme = DOC.parent.parent / "README.md"
    assert replicates_report.current_block(readme, replicates_report.README_BEGIN, replicates_report.README_END) == \
        replicates_report.readme_block(state)


def test_docs_results_claims_block_is_regenerated_from_the_committed_cells(state):
    doc = DOC.parent / "results.md"
    assert replicates_report.current_block(doc, replicates_report.CLAIMS_BEGIN, replicates_report.CLAIMS_END) == \
        replicates_report.claims_block(state)


def test_the_speed_line_names_each_statistic_with_its_ratio():
    def trial(median, mean, p90):
        return {"latency_charged_median_ms": median, "latency_charged_mean_ms": mean, "latency_charged_p90_ms": p90}

    line = replicates_report.speed_line({"fardp": [trial(7, 20, 45), trial(8, 22, 44)],
                                         "implicit_rdp": [trial(51, 52, 61)]})
    assert "the median of the trials' median steps 7.5 against 51.0 ms (6.8× less)" in line
    assert "the mean of their mean steps 21.0 against 52.0 ms (2.5× less)" in line
    slower = replicates_report.speed_line({"fardp": [trial(60, 60, 60)], "implicit_rdp": [trial(30, 30, 30)]})
    assert "60.0 against 30.0 ms (2.0× more)" in slower and "less" not in slower
    assert "the median of their 90th-percentile steps 44.5 against 61.0 ms (1.4× less)" in line


def test_the_retests_own_verdicts_come_from_a_lab_of_their_own(state):
    """What the changed-claims table and the README compare against: the re-test imported whole, apart from the
    replicates' lab (which holds its seed-0 cells already), judged on its final block as docs/results.md reports it."""
    final = state["retest_verdicts"]
    words = {v["claim"]: v["verdict"] for v in final["verdicts"]}
    assert words["Table I: FA-RDP > ImplicitRDP"] == "undecided"
    assert words["Table I: ImplicitRDP > RDP"] == "supported"


def test_a_training_carried_unfinished_is_listed_with_its_stage_and_step(tmp_path):
    """The block says which trainings are under way between labs (the committed ``unfinished/`` folders), so that
    the count of cells in is not read as a campaign that stopped."""
    import json

    run = tmp_path / "unfinished" / "dual_button_press" / "fardp" / "train_seed_2"
    run.mkdir(parents=True)
    (run / "carried.json").write_text(json.dumps({
        "format": "fardp-unfinished-1", "node": "train/fardp/dual_button_press/2", "row": "fardp", "train_seed": 2,
        "task": "dual_button_press", "stage": "stage1", "step": 7500,
        "config": {"stage1": {"optim": {"steps": 10000}}}, "files": {}}))
    assert replicates_report.under_way(tmp_path) == [
        "FA-RDP (Ours), training seed 2, Button: stage1 at step 7,500 of 10,000"]
    assert replicates_report.under_way(tmp_path / "nothing here") == []
