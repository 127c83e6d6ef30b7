"""docs/replicates.md's replicates block is what the committed cells give: benchmarks/replicates_report.py imports them
(and the re-test's seed-0 networks) into a throwaway lab, which checks each against campaigns/replicates_v1.yaml,
and formats its state; stale, the test fails."""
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


def test_a_claim_whose_verdict_changed_since_the_single_network_retest_says_so_on_its_line():
    retest = {"block": "final", "verdicts": [
        {"claim": "Table I: FA-RDP > ImplicitRDP", "verdict": "undecided"},
        {"claim": "Table I: ImplicitRDP > RDP", "verdict": "supported"},
        {"claim": "Table I: Regression > DP", "verdict": "supported"}]}
    blocks = [{"block": "final", "verdicts": [
        {"claim": "Table I: FA-RDP > ImplicitRDP", "verdict": "undecided"},
        {"claim": "Table I: ImplicitRDP > RDP", "verdict": "supported"},
        {"claim": "Table I: Regression > DP", "verdict": "no data"}]},
        {"block": "confirmation", "verdicts": [
            {"claim": "Table I: FA-RDP > ImplicitRDP", "verdict": "contradicted"},
            {"claim": "Table I: ImplicitRDP > RDP", "verdict": "supported"},
            {"claim": "Table I: Regression > DP", "verdict": "no data"}]}]
    lines = replicates_report.changed_since_retest(retest, blocks)
    assert lines[2] == ("| claim | re-test: one network, final block | three networks, final block | "
                        "three networks, confirmation block | changed |")
    assert ("| Table I: FA-RDP > ImplicitRDP | undecided | undecided | contradicted | "
            "confirmation: undecided → contradicted |") in lines
    assert "| Table I: ImplicitRDP > RDP | supported | supported | supported | no |" in lines
    assert not any("Regression > DP" in x for x in lines)  # rows the replicates do not run decide nothing here


def test_the_retests_own_verdicts_come_from_a_lab_of_their_own():
    """What the changed-claims table compares against: the re-test imported whole, apart from the replicates'
    lab (which holds its seed-0 cells already), judged on its final block as docs/results.md reports it."""
    final = replicates_report.retest_verdicts()
    words = {v["claim"]: v["verdict"] for v in final["verdicts"]}
    assert words["Table I: FA-RDP > ImplicitRDP"] == "undecided"
    assert words["Table I: ImplicitRDP > RDP"] == "supported"
