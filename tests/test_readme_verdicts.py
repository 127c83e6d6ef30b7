"""The README's claims say what the verdicts say, word for word: its list of the paper's claims is a block that
benchmarks/replicates_report.py writes from the lab's verdicts (tests/test_replicates_report.py fails when the
committed README's block is not what the committed cells give). Here: what the block says, on verdicts made up to
cover each case, before every replicate cell is in and after."""
import re
from pathlib import Path

from benchmarks import doc_block
from benchmarks import replicates_report as rr
from fardp.campaign.spec import load_spec
from fardp.eval.verdicts import CLAIMS
from tests.test_readme import MAX_README_CHARS, MAX_RESULTS_BYTES

ROOT = Path(__file__).resolve().parents[1]

WORDS = ("Supported", "Equivalent within ±10 points", "Contradicted", "Undecided")
REPLICATED = {"Table I: FA-RDP > ImplicitRDP", "Table I: ImplicitRDP > RDP", "Table II: FA-RDP > HF-distilled alone",
              "Table III: HF-distilled alone > HF alone", "Fig. 8: HF-distilled alone covers fewer lanes than FA-RDP",
              "Fig. 9: FA-RDP's sigma is lower before contact than in contact"}


def _v(claim, word, d=0.0, seed=True):
    """A verdict as the lab's JSON gives it; the Fig. 8 and Fig. 9 claims carry no difference."""
    numbered = not claim.startswith("Fig.")
    return {"claim": claim, "verdict": word, "margin": 0.1,
            "difference": d if numbered else None, "ci": [d - 0.07, d + 0.07] if numbered else None,
            "seed_difference": d if numbered and seed else None,
            "seed_ci": [d - 0.09, d + 0.09] if numbered and seed else None}


def _state(done: bool, final: dict[str, str], confirmation: dict[str, str], retest: dict[str, str],
           d: float = -0.05, latency: dict | None = None) -> dict:
    cells = [{"task": "dual_box_flip", "row": "fardp", "train_seed": s, "block": b,
              "state": "done" if done or s == 0 else "queued"} for s in (0, 1, 2) for b in ("final", "confirmation")]
    block = lambda name, words: {"block": name, "verdicts": [  # noqa: E731
        _v(c.name, words.get(c.name, "no data") if c.name in REPLICATED else "no data", d) for c in CLAIMS]}
    return {"spec": load_spec(rr.SPEC), "status": {"cells": cells}, "confirmation": latency or LATENCY,
            "retest_verdicts": {"block": "final", "verdicts": [_v(c.name, retest[c.name], -d / 2.5, seed=False)
                                                                for c in CLAIMS]},
            "verdicts": [block("final", final), block("confirmation", confirmation)]}


LATENCY = {row: [{"latency_charged_median_ms": m, "latency_charged_mean_ms": mean, "latency_charged_p90_ms": p90}]
           for row, m, mean, p90 in (("fardp", 7.0, 20.0, 44.0), ("implicit_rdp", 49.0, 50.0, 60.0))}
RETEST = {c.name: "undecided" for c in CLAIMS} | {"Table I: ImplicitRDP > RDP": "supported",
                                                   "Table III: HF alone > MeanFlow": "supported"}


def _segments(block: str) -> dict[str, str]:
    """(part, word) -> the text after "Word:" up to the next word, per sentence group: part 0 is the replicates'
    list (or the only one), part 1 the one-network list that follows "The rest"."""
    text = " ".join(block.split())
    parts = text.split("The rest, one network", 1)
    out = {}
    for i, part in enumerate(parts):
        marks = sorted((m.start(), m.group(1)) for m in re.finditer(rf"({'|'.join(map(re.escape, WORDS))}):", part))
        for j, (start, word) in enumerate(marks):
            out[(i, word)] = part[start:(marks[j + 1][0] if j + 1 < len(marks) else len(part))]
    return out


def _short(name):
    return next(c.short for c in CLAIMS if c.name == name)


def _only_under(segs, part, claim, word):
    """``claim`` is named under ``word`` in ``part`` and under no other word anywhere."""
    short = _short(claim)
    assert short in segs[(part, word)], (claim, word)
    for (p, w), text in segs.items():
        if (p, w) != (part, word):
            assert short not in text, f"{claim!r} is under {w}: too"


def test_before_every_cell_is_in_the_readme_lists_the_single_network_verdicts_and_counts_the_cells():
    block = " ".join(rr.readme_block(_state(False, {}, {}, RETEST)).split())
    segs = _segments(block)
    for c in CLAIMS:
        _only_under(segs, 0, c.name, RETEST[c.name].capitalize())
    assert block.count("No claim contradicted.") == 1 and "**2 of 6 cells in**" in block and "no verdict" in block
    assert "+2.0 [-5.0, +9.0]" in segs[(0, "Supported")]  # the re-test's difference and its trials' interval
    assert "median 7.0 vs 49.0 ms (7.0× less)" in block and "mean 20.0 vs 50.0 ms (2.5× less)" in block


def test_once_every_cell_is_in_each_claim_is_under_its_replicate_word_with_both_blocks_and_what_changed():
    final = {c: "supported" for c in REPLICATED} | {"Table I: FA-RDP > ImplicitRDP": "undecided"}
    confirmation = dict(final) | {"Table I: FA-RDP > ImplicitRDP": "contradicted"}
    block = " ".join(rr.readme_block(_state(True, final, confirmation, RETEST)).split())
    segs = _segments(block)
    headline = _short("Table I: FA-RDP > ImplicitRDP")
    # blocks that disagree: under each word, its block named, with that block's interval over training seeds
    assert f"{headline} (final -5.0 [-14.0, +4.0])" in segs[(0, "Undecided")]
    assert f"{headline} (confirmation -5.0 [-14.0, +4.0])" in segs[(0, "Contradicted")]
    assert "No claim contradicted." not in block
    # blocks that agree: once, both intervals
    assert f"{_short('Table I: ImplicitRDP > RDP')} (-5.0 [-14.0, +4.0]; -5.0 [-14.0, +4.0])" in segs[(0, "Supported")]
    assert _short("Fig. 8: HF-distilled alone covers fewer lanes than FA-RDP") in segs[(0, "Supported")]
    # what changed since one network per cell, said on its own
    changed = block[block.index("Changed since one network per cell:"):block.index("Speed")]
    was_undecided = changed[changed.index("was undecided:"):]
    assert headline in was_undecided and _short("Table II: FA-RDP > HF-distilled alone") in was_undecided
    assert _short("Table I: ImplicitRDP > RDP") not in changed  # supported then and now
    # the claims the replicates do not run keep the re-test's word, said to be one network's
    for c in CLAIMS:
        if c.name not in REPLICATED:
            _only_under(segs, 1, c.name, RETEST[c.name].capitalize())
    assert "p90 44.0 vs 60.0 ms (1.4× less)" in block


def test_an_equivalent_verdict_names_its_margin_and_no_claim_contradicted_is_said_once_after_the_last_list():
    final = {c: "equivalent" if not c.startswith("Fig.") else "supported" for c in REPLICATED}
    block = " ".join(rr.readme_block(_state(True, final, final, RETEST)).split())
    # a "greater" claim found equivalent: neither row better by the margin, and it reads so
    assert "Equivalent within ±10 points: the headline FA-RDP ≈ ImplicitRDP (" in block
    assert block.count("No claim contradicted.") == 1
    assert block.index("No claim contradicted.") > block.index("The rest, one network")


def test_a_claim_one_block_alone_decides_is_listed_with_that_block_named():
    final = {c: "supported" for c in REPLICATED}
    confirmation = {c: w for c, w in final.items() if c != "Table I: ImplicitRDP > RDP"}  # no data there
    block = " ".join(rr.readme_block(_state(True, final, confirmation, RETEST)).split())
    assert f"{_short('Table I: ImplicitRDP > RDP')} (final -5.0 [-14.0, +4.0])" in _segments(block)[(0, "Supported")]
    assert "The rest" in block and _short("Table I: ImplicitRDP > RDP") not in block.split("The rest")[1]


def _longest_complete_state() -> dict:
    """Every cell in, every replicated claim's blocks disagreeing, and wide latency numbers: the longest blocks."""
    final = {c: "equivalent" if not c.startswith("Fig.") else "undecided" for c in REPLICATED}
    confirmation = {c: "contradicted" for c in REPLICATED}
    wide = {row: [{k: 10 * v + 0.3 for k, v in trials[0].items()}] for row, trials in LATENCY.items()}
    return _state(True, final, confirmation, RETEST, d=-0.123, latency=wide)  # "-12.3 [-21.3, -3.3]"


def _page_bytes_with(page: Path, block: str, begin: str, end: str) -> int:
    """The page's size once ``--write`` has put ``block`` in (the same replacement write_block makes)."""
    return len(doc_block.replace(page.read_text(encoding="utf-8"), block, begin, end).encode())


def test_the_readme_stays_within_its_limit_once_every_cell_is_in():
    """The block grows when the replicates decide (two intervals a claim, what changed, the speed): the README with
    that block, every replicated claim's blocks disagreeing (the longest case), still fits."""
    block = rr.readme_block(_longest_complete_state())
    assert _page_bytes_with(ROOT / "README.md", block, rr.README_BEGIN, rr.README_END) <= MAX_README_CHARS


def test_the_results_page_stays_within_its_limit_once_every_cell_is_in():
    """docs/results.md's claims block grows from a line to a table once every cell is in (a row a claim with both
    blocks' intervals and what changed, then the speed line); with the longest case the page still fits, so the
    verdicts can be written in without cutting the page's account of them."""
    block = rr.claims_block(_longest_complete_state())
    assert "| changed |" in block  # the complete block, not the count of cells
    n = _page_bytes_with(ROOT / "docs" / "results.md", block, rr.CLAIMS_BEGIN, rr.CLAIMS_END)
    assert n <= MAX_RESULTS_BYTES, f"docs/results.md would have {n} bytes with every verdict in"
