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
