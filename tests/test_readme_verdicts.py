"""The README's claims say what the verdicts say, word for word: each claim it names sits under the verdict word
(Supported / Undecided / Contradicted) that the generated block of docs/results.md gives it, and "None
contradicted" only where none is. A claim that changes its verdict in the committed results fails this test until
the README follows."""
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SECTION = "## The re-test of the paper's claims"
# how the README names each claim (it is short; the results page names them in full)
PHRASES = {
    "Table I: FA-RDP > ImplicitRDP": "FA-RDP > ImplicitRDP",
    "Table I: ImplicitRDP > RDP": "ImplicitRDP > RDP",
    "Table I: RDP > Regression": "RDP > Regression",
    "Table I: Regression > DP": "Regression > DP",
    "Table II: FA-RDP > HF-distilled alone": "the gains of switching (Table II)",
    "Table III: HF-distilled alone > HF alone": "of distillation (Table III)",
    "Table III: HF alone > MeanFlow": "both MeanFlow claims",
    "Table III: MeanFlow ~ Consistency": "both MeanFlow claims",
    "Fig. 8: HF-distilled alone covers fewer lanes than FA-RDP": "Fig. 8",
    "Fig. 9: FA-RDP's sigma is lower before contact than in contact": "σ low before contact (Fig. 9)",
}
WORDS = ("Supported", "Undecided", "Contradicted")


def results_verdicts() -> dict[str, str]:
    """claim -> verdict word, from the verdict lines of docs/results.md's generated block (an "equivalent"
    line's claim is followed by its margin, after a colon)."""
    from benchmarks import doc_block, results_report

    text = doc_block.current((ROOT / "docs" / "results.md").read_text(encoding="utf-8"),
                             results_report.begin_marker(results_report.DEFAULT_RESULTS), results_report.END_MARKER)
    found = re.findall(r"^(SUPPORTED|UNDECIDED|CONTRADICTED|EQUIVALENT|NO DATA)\s+(.+?)(?:: equivalent within .*)?$",
                       text, re.M)
    return {claim.strip(): word.capitalize() for word, claim in found}


def readme_segments() -> dict[str, str]:
    """verdict word -> the README's text after "Word:" up to the next word (the claims it lists under it)."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = " ".join(text[text.index(SECTION):].split("\n## ", 1)[0].split())
    marks = sorted((m.start(), m.group(1)) for m in re.finditer(rf"\b({'|'.join(WORDS)}):", section))
    return {word: section[start:(marks[i + 1][0] if i + 1 < len(marks) else len(section))]
            for i, (start, word) in enumerate(marks)}


def _names(segment: str, phrase: str, others: list[str]) -> bool:
    """Whether ``phrase`` is named in ``segment`` as a claim of its own, not only inside a longer phrase (so
    "Fig. 8" would not be found inside a phrase such as "unlike Fig. 8's lanes" of another claim)."""
    for other in others:
        if phrase != other and phrase in other:
            segment = segment.replace(other, "")
    return phrase in segment


def test_each_claim_the_readme_names_is_under_its_verdict_word():
    verdicts, segments = results_verdicts(), readme_segments()
    assert set(PHRASES) <= set(verdicts), "a claim of the README has no verdict line in docs/results.md"
    phrases = list(set(PHRASES.values()))
    for claim, phrase in PHRASES.items():
        word = verdicts[claim]
        assert word in WORDS, f"{claim!r} is {word.lower()} in docs/results.md: say it in the README and here"
        assert word in segments, f"the README lists no {word} claims, but {claim!r} is {word.lower()}"
        assert _names(segments[word], phrase, phrases), f"README: {phrase!r} is not under {word}:"
        for other in set(segments) - {word}:
            assert not _names(segments[other], phrase, phrases), \
                f"README: {phrase!r} is under {other}:, but its verdict is {word.lower()}"


def test_the_readme_says_none_contradicted_only_when_none_is():
    text = " ".join((ROOT / "README.md").read_text(encoding="utf-8").split())
    contradicted = [c for c, w in results_verdicts().items() if w == "Contradicted" and c in PHRASES]
    assert ("None contradicted" in text) == (not contradicted)
