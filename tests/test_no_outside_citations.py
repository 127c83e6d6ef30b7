"""Nothing in the repository cites a file outside it (issue 44): the design notes that code and docs once
pointed at (a DESIGN.md beside the checkout) are not part of it; docs/architecture.md and docs/method.md are."""
from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
OUTSIDE = re.compile(r"DESIGN\.md|DESIGN §|DESIGN's|\.\./shared/")


def tracked_files() -> list[Path]:
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, text=True, timeout=60)
    except OSError:
        out = None
    if out is None or out.returncode != 0:
        pytest.skip("not a git checkout: the tracked files are unknown")
    return [ROOT / p for p in out.stdout.split("\0") if p]


def test_no_file_cites_design_notes_outside_the_repository():
    me = Path(__file__).resolve()
    hits = []
    for path in tracked_files():
        if path.resolve() == me or not path.is_file():
            continue
        try:
            text = path.read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError):
            continue  # binary files (weights, images)
        hits += [f"{path.relative_to(ROOT)}:{n}: {line.strip()}" for n, line in enumerate(text.splitlines(), 1)
                 if OUTSIDE.search(line)]
    assert not hits, "\n".join(hits)


def test_the_architecture_doc_exists_and_is_linked():
    doc = ROOT / "docs" / "architecture.md"
    assert doc.exists()
    assert "architecture.md" in (ROOT / "docs" / "index.md").read_text()
