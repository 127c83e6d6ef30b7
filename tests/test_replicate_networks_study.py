"""benchmarks/studies/replicate_networks.py reads the committed replicate cells (seed 0's final cell the re-test's
trials, in the campaign's folder) and gives back what the notebook page on FA-RDP's box networks quotes."""
from benchmarks.studies import replicate_networks as study


def test_seed_zero_final_is_the_retests_cell_and_the_others_are_the_campaigns():
    nets = study.network_rows("dual_box_flip", "fardp", "final")
    assert sorted(nets) == [0, 1, 2]
    assert [sum(r["success"] for r in nets[s]) for s in (0, 1, 2)] == [30, 39, 37]
    assert all(r.get("latency_charged_mean_ms") is None for r in nets[0])  # the re-test kept the median only
    assert sorted(study.network_rows("dual_box_flip", "fardp", "confirmation")) == [0, 1, 2]


def test_the_box_page_numbers_come_back():
    text = study.report("dual_box_flip", ["fardp", "implicit_rdp"])
    assert "| FA-RDP (Ours) | final | 1 | 39/100 | 1.5 | 10.5 | 7.1 | other:excess_force 34, timeout 24," in text
    assert "| FA-RDP (Ours) | final | 0 | 30/100 | 3.5 | – | 7.4 |" in text
    assert "| FA-RDP (Ours) | final | Q = 2.1, p = 0.36 | 0–1: 67, 0–2: 55, 1–2: 48 |" in text
    assert "| ImplicitRDP | final | 0 | 43/100 | – | – |" in text  # no τ, one network so far: no Q
