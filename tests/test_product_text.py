"""The product speaks of the project, never of the work that made it: no product text dates something by a
numbered work round ("session 18", "session-27 block") or speaks of passing a half-trained network from one
round to the next ("hand-over", "handover", "this session", "next session"). History is dated by date and
commit (docs/protocol.md's changelog, the notebook pages).

Product text is the README, every page of docs/, the benchmarks' docs and the text of their scripts (comments
and string literals: docstrings, help, printed lines), and the comments and strings of fardp/, backend/ and
frontend/. Committed result files (benchmarks/results/, benchmarks/studies/results/) are records, not text, and
are not read; but no committed file's name carries a work round, since docs cite files by name. A word like
"session" on its own is fine: an HTTP or browser session, an SQLAlchemy Session.
"""
from __future__ import annotations

import io
import re
import subprocess
import tokenize
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

RECORDS = ("benchmarks/results/", "benchmarks/studies/results/")

WORK_ROUND = re.compile(
    r"\bsessions?[ _-]?\d+"                                     # session 18, session-27, sessions 8-11
    r"|\bhand-?overs?\b"                                         # hand-over, handover, hand-overs
    r"|\b(?:this|next|previous|earlier|later|that) sessions?\b",  # this session, the next session
    re.IGNORECASE)


# in a file's name the round number may follow an underscore, which \b above does not see: e2e_button_session7
FILE_ROUND = re.compile(r"sessions?[ _-]?\d+", re.IGNORECASE)


def work_round_phrases(text: str) -> list[str]:
    return [m.group(0) for m in WORK_ROUND.finditer(text)]


def python_text(source: str) -> list[tuple[int, str]]:
    """(line, text) of every comment and string literal of a Python file: its prose, not its identifiers."""
    kinds = {tokenize.COMMENT, tokenize.STRING} | {getattr(tokenize, "FSTRING_MIDDLE", tokenize.STRING)}
    return [(tok.start[0], tok.string) for tok in tokenize.generate_tokens(io.StringIO(source).readline)
            if tok.type in kinds]


def product_files() -> list[Path]:
    files = [ROOT / "README.md", *(ROOT / "docs").rglob("*.md")]
    files += [p for p in (ROOT / "benchmarks").rglob("*") if p.suffix in (".md", ".py")]
    files += [p for top in ("campaigns", "configs") for p in (ROOT / top).rglob("*.yaml")]  # specs' comments
    for top in ("fardp", "backend", "frontend"):
        files += [p for p in (ROOT / top).rglob("*") if p.suffix in (".py", ".js", ".html", ".css")]
    rel = lambda p: p.relative_to(ROOT).as_posix()  # noqa: E731
    return sorted(p for p in files if not rel(p).startswith(RECORDS) and "__pycache__" not in p.parts)


def offending_lines(path: Path) -> list[str]:
    text = path.read_text(encoding="utf-8")
    if path.suffix == ".py":
        pieces = python_text(text)
    else:  # Markdown, JavaScript, HTML, CSS: the whole text (their identifiers never name a work round)
        pieces = list(enumerate(text.splitlines(), start=1))
    return [f"{path.relative_to(ROOT)}:{line}: {phrase!r}" for line, piece in pieces
            for phrase in work_round_phrases(piece)]


def test_no_product_text_dates_by_work_round_or_speaks_of_hand_overs():
    found = [hit for path in product_files() for hit in offending_lines(path)]
    assert not found, ("product text dates by a numbered work round or speaks of hand-overs (date it, and name "
                       "the commit, instead):\n" + "\n".join(found))


def test_the_scan_covers_the_product_and_leaves_out_only_the_records():
    names = {p.relative_to(ROOT).as_posix() for p in product_files()}
    assert {"README.md", "docs/results.md", "docs/protocol.md", "benchmarks/results_report.py",
            "backend/settings.py", "frontend/static/js/api.js", "campaigns/retest_v4.yaml"} <= names
    assert not any(n.startswith(RECORDS) for n in names)


def test_no_committed_file_is_named_after_a_work_round():
    """A record keeps its history inside, but its name is what docs cite: benchmarks/results/e2e_button_run_d.jsonl,
    not ..._session8.jsonl."""
    files = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                           capture_output=True, text=True, check=True).stdout.splitlines()
    named = [p for p in files if (ROOT / p).exists()
             and (FILE_ROUND.search(Path(p).name) or WORK_ROUND.search(Path(p).name.replace("_", " ")))]
    assert not named, named


@pytest.mark.parametrize("text", [
    "the last cell (session 27)", "the session-24 block", "Sessions 8-11", "resumed from its hand-over",
    "benchmarks/handover/", "HANDOVER folder", "not done this session", "goes on next session"])
def test_work_round_phrases_are_caught(text):
    assert work_round_phrases(text)


@pytest.mark.parametrize("text", [
    "the dashboard's session cookie", "an SQLAlchemy Session per request", "make_session_factory(engine)",
    "revoking the token ends its sessions", "backend/auth/session.py", "a browser session"])
def test_sessions_of_http_and_sqlalchemy_are_fine(text):
    assert not work_round_phrases(text)


def test_identifiers_are_not_prose_but_comments_and_strings_are():
    source = 'HANDOVER = "fardp_stage1"  # a folder for the next session\nretire_handover(x)\n"""session 18"""\n'
    hits = [p for _, piece in python_text(source) for p in work_round_phrases(piece)]
    assert hits == ["next session", "session 18"]
