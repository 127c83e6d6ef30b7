"""The README stays a user's README: short, its links resolve, and its quick start runs as written.

1. README.md is at most 10,000 characters (issue 24: findings go to docs/, not to the README).
2. Every relative link (and image) in README.md and in every docs/**/*.md points to a file that exists,
   and a link's #anchor, into another Markdown file or within the page, names one of its headings (GitHub's
   slugs).
3. The quick start's train-and-evaluate block (the first ``bash`` block under "## Quick start: train and
   evaluate") runs line by line, verbatim, in a temporary folder: the tiny preset end to end.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path
from urllib.parse import unquote

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
MAX_README_CHARS = 10_000
MAX_RESULTS_BYTES = 30_000  # docs/results.md: the current result only
QUICK_START_HEADING = "## Quick start: train and evaluate"

# [text](target) and ![alt](target); a target may carry a "title" after a space.
LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
FENCE = re.compile(r"^```[^\n]*\n.*?^```", re.S | re.M)
INLINE_CODE = re.compile(r"`[^`\n]*`")


def markdown_files() -> list[Path]:
    return [README, *sorted((ROOT / "docs").rglob("*.md"))]


def relative_links(path: Path) -> list[str]:
    text = INLINE_CODE.sub("", FENCE.sub("", path.read_text(encoding="utf-8")))
    out = []
    for target in LINK.findall(text):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I):
            continue  # http:, https:, mailto: ...
        out.append(target)
    return out


def quick_start_commands() -> list[str]:
    """The shell lines of the first ```bash block after the quick-start heading (comments, blank lines dropped)."""
    text = README.read_text(encoding="utf-8")
    start = text.index(QUICK_START_HEADING)
    section = text[start:].split("\n## ", 1)[0]
    block = re.search(r"^```bash\n(.*?)^```", section, re.S | re.M)
    assert block, f"no ```bash block under {QUICK_START_HEADING!r}"
    lines = [ln.split(" #")[0].strip() for ln in block.group(1).splitlines()]
    return [ln for ln in lines if ln and not ln.startswith("#")]


def test_readme_is_short():
    # counted in bytes, as `wc -c` and the review count it: σ, – and → are two or three bytes each
    n = len(README.read_bytes())
    assert n <= MAX_README_CHARS, f"README.md has {n} bytes (at most {MAX_README_CHARS}); move detail to docs/"


def test_readme_has_no_session_notes():
    text = README.read_text(encoding="utf-8")
    assert not re.search(r"\bSession \d+", text), "session-by-session findings belong in docs/notebook/"


def heading_slugs(path: Path) -> set[str]:
    """GitHub's heading anchors: lower case, punctuation dropped, spaces to hyphens, repeats numbered."""
    slugs, seen = set(), {}
    for line in FENCE.sub("", path.read_text(encoding="utf-8")).splitlines():
        if m := re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", line):
            slug = re.sub(r"[^\w\- ]", "", m.group(1).strip().lower()).replace(" ", "-")
            n = seen.get(slug, 0)
            seen[slug] = n + 1
            slugs.add(slug if n == 0 else f"{slug}-{n}")
    return slugs


@pytest.mark.parametrize("path", markdown_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(path: Path):
    missing = []
    for target in relative_links(path):
        file_part, _, anchor = target.partition("#")
        file_part = unquote(file_part.split("?", 1)[0])
        dest = path.parent / file_part if file_part else path  # "#anchor" alone: a heading of this page
        if file_part and not dest.exists():
            missing.append(target)
        elif anchor and dest.is_file() and dest.suffix == ".md" and anchor not in heading_slugs(dest):
            missing.append(target)
    assert not missing, f"{path.relative_to(ROOT)} links to missing files or headings: {missing}"


def test_readme_links_every_docs_page():
    linked = {(README.parent / t.split("#", 1)[0]).resolve() for t in relative_links(README)}
    for name in ("method.md", "service.md", "robot.md", "results.md"):
        assert (ROOT / "docs" / name).resolve() in linked, f"README.md does not link docs/{name}"


def test_quick_start_block_is_the_tiny_path():
    cmds = quick_start_commands()
    assert [c.split()[:2] for c in cmds] == [
        ["fardp", "demos"], ["fardp", "train"], ["fardp", "train"], ["fardp", "train"], ["fardp", "eval"]]
    assert "--config tiny" in cmds[1], "the first try must use the tiny preset (test-sized)"
    assert "--trials" in cmds[-1]


def _fardp_executable() -> str:
    here = Path(sys.executable).parent / "fardp"
    return str(here) if here.exists() else (shutil.which("fardp") or pytest.skip("the fardp command is not installed"))


@pytest.mark.slow
@pytest.mark.timeout(3600)  # ~1-2 min on a quiet 2-core machine; 20+ min at nice 19 beside long trainings
def test_quick_start_runs_as_written(tmp_path: Path):
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"),
               PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])))
    fardp = _fardp_executable()
    outputs = []
    for line in quick_start_commands():
        argv = shlex.split(line)
        assert argv[0] == "fardp"
        proc = subprocess.run([fardp, *argv[1:]], cwd=tmp_path, env=env, capture_output=True, text=True)
        assert proc.returncode == 0, f"`{line}` failed ({proc.returncode}):\n{proc.stdout[-2000:]}\n{proc.stderr[-3000:]}"
        outputs.append(proc.stdout)
    for stage in ("stage1", "stage2", "stage3"):  # the run folder's one layout (fardp.rundir)
        assert (tmp_path / "runs/tiny" / stage / f"{stage}.pt").exists(), stage
    # the eval line prints k/n with a Wilson interval and writes its trial records where the README says
    assert re.search(r"success \d+/2 .*Wilson 95%", outputs[-1]), outputs[-1]
    assert "runs/tiny/eval-dual_button_press/" in README.read_text(encoding="utf-8")
    assert list((tmp_path / "runs/tiny/eval-dual_button_press").glob("*.json"))


def test_the_docs_index_lists_every_page():
    """docs/index.md describes every page of docs/: a page added without an entry there fails here."""
    index = ROOT / "docs" / "index.md"
    linked = {(index.parent / t.split("#", 1)[0]).resolve() for t in relative_links(index)}
    pages = {p.resolve() for p in (ROOT / "docs").rglob("*.md")} - {index.resolve()}
    missing = sorted(str(p.relative_to(ROOT)) for p in pages - linked)
    assert not missing, f"docs/index.md does not list: {missing}"


def test_results_page_is_the_current_result_only():
    # the current result (the generated block, the account, how to reproduce a cell); studies go to docs/notebook/
    n = len((ROOT / "docs" / "results.md").read_bytes())
    assert n <= MAX_RESULTS_BYTES, f"docs/results.md has {n} bytes (at most {MAX_RESULTS_BYTES}): move studies to docs/notebook/"
