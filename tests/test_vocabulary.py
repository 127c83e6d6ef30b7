"""Issue 44: each vocabulary has one module (``fardp/vocabulary/``), and code imports it instead of spelling a
copy: no task name, alias map or default τ as a literal in the code of fardp, the backend, the frontend or the
benchmarks; every command takes a task's alias and refuses an unknown task with one message; the API's meta
endpoint hands the vocabularies to the dashboard."""
from __future__ import annotations

import ast
import re
import sys
import tokenize
from pathlib import Path

import pytest

from fardp.vocabulary.runtime import CALIBRATION_FILE, DEFAULT_TAU
from fardp.vocabulary.tasks import ALIASES, TASK_NAMES, UnknownTask, resolve_task

ROOT = Path(__file__).resolve().parent.parent
CODE = ("fardp", "backend", "benchmarks", "migrations")
VOCABULARY = ROOT / "fardp" / "vocabulary"


def _python_files():
    for top in CODE:
        for path in sorted((ROOT / top).rglob("*.py")):
            if VOCABULARY not in path.parents:
                yield path


def _default_taus(path: Path):
    """Lines where the number DEFAULT_TAU stands alone (a default, an assignment, an argument); one inside a list
    or tuple is a point of a grid (a τ sweep), not the default."""
    tree = ast.parse(path.read_text())
    grids = {id(c) for node in ast.walk(tree) if isinstance(node, (ast.List, ast.Tuple, ast.Set)) for c in node.elts}
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and type(node.value) is float and node.value == DEFAULT_TAU \
                and id(node) not in grids:
            yield node.lineno


def _literals(path: Path):
    """(line, value) of every string literal of a Python file (f-string parts included)."""
    with open(path, "rb") as f:
        for tok in tokenize.tokenize(f.readline):
            if tok.type == tokenize.STRING:
                try:
                    yield tok.start[0], ast.literal_eval(tok.string)
                except (ValueError, SyntaxError):  # an f-string: its text between the fields
                    for part in re.split(r"\{[^}]*\}", tok.string):
                        yield tok.start[0], part.strip("'\"fr")
            elif getattr(tokenize, "FSTRING_MIDDLE", None) == tok.type:
                yield tok.start[0], tok.string


def test_no_task_name_or_default_tau_literal_outside_the_vocabulary():
    found = []
    for path in _python_files():
        for line, value in _literals(path):
            if value in TASK_NAMES or value == CALIBRATION_FILE:
                found.append(f"{path.relative_to(ROOT)}:{line}: {value!r}")
        found += [f"{path.relative_to(ROOT)}:{line}: {DEFAULT_TAU} (the default τ)" for line in _default_taus(path)]
    assert not found, "literal copies of fardp.vocabulary:\n" + "\n".join(found)


def test_no_task_name_or_default_tau_in_the_frontends_code():
    names = "|".join(map(re.escape, TASK_NAMES))
    pattern = re.compile(rf"[\"'`]({names})[\"'`]|(?<![\d.])3\.5(?![\d])")
    found = []
    for path in sorted((ROOT / "frontend").rglob("*")):
        if path.suffix in (".js", ".html"):
            for i, text in enumerate(path.read_text().splitlines(), 1):
                if pattern.search(text.split("//")[0]):
                    found.append(f"{path.relative_to(ROOT)}:{i}: {text.strip()}")
    assert not found, "the dashboard reads these from GET /api/v1/meta:\n" + "\n".join(found)


def test_the_alias_map_is_spelled_once():
    copies = [p for p in _python_files() if re.search(r"[\"']box[\"']\s*:", p.read_text())]
    assert not copies, copies


def test_aliases_resolve_and_an_unknown_task_has_one_message():
    assert [resolve_task(a) for a in ALIASES] == [ALIASES[a] for a in ALIASES]
    assert resolve_task(TASK_NAMES[0]) == TASK_NAMES[0]
    with pytest.raises(UnknownTask, match=r"unknown task 'cup'; known tasks: .*\(aliases: box=") as e:
        resolve_task("cup")
    assert isinstance(e.value, KeyError) and isinstance(e.value, ValueError)


@pytest.mark.parametrize("argv", [
    ["eval", "--policy", "/nonexistent", "--task", "cup"],
    ["pipeline", "--task", "cup", "--out", "/tmp/never"],
    ["deploy", "--policy", "/nonexistent", "--robot", "sim", "--task", "cup"],
    ["collect", "--robot", "sim", "--task", "cup", "--out", "/tmp/never"],
    ["demos", "--task", "cup", "--out", "/tmp/never.zarr"],
    ["calibrate", "--policy", "/nonexistent", "--task", "cup"],
])
def test_every_command_refuses_an_unknown_task_with_the_one_message(argv):
    from fardp.cli import main

    with pytest.raises(SystemExit) as e:
        main(argv)
    assert str(e.value) == f"fardp {argv[0]}: {_unknown('cup')}"


def _unknown(name):
    try:
        resolve_task(name)
    except UnknownTask as e:
        return e


def test_every_command_takes_an_alias(tmp_path):
    """`fardp pipeline --task button` runs the button task (the demos stage of a tiny run, one episode): the
    run records the full name, as every command stores it."""
    import json

    from fardp.cli import main

    out = tmp_path / "run"
    assert main(["pipeline", "--task", "button", "--out", str(out), "--stages", "demos", "demos.episodes=1",
                 "demos.workers=1"]) == 0
    assert json.loads((out / "demos" / "DONE.json").read_text())["task"] == ALIASES["button"]
    assert json.loads((out / "spec.json").read_text())["task"] == ALIASES["button"]


def test_the_meta_endpoint_hands_the_vocabularies_to_the_dashboard(tmp_path):
    sys.path.insert(0, str(ROOT / "tests" / "backend"))
    from lab_helpers import Lab

    from backend.migrate import upgrade
    from fardp.vocabulary.config_keys import NON_BEHAVIOURAL_KEYS
    from fardp.vocabulary.stages import STAGE_ORDER, TRAINING_STAGES

    url = f"sqlite:///{tmp_path / 'lab.sqlite'}"
    upgrade(url)
    meta = Lab(url, tmp_path / "data").get("/meta", role="viewer").json()
    assert meta["tasks"] == list(TASK_NAMES) and meta["task_aliases"] == ALIASES
    assert meta["stages"] == list(STAGE_ORDER) and meta["training_stages"] == list(TRAINING_STAGES)
    assert meta["default_tau"] == DEFAULT_TAU and meta["calibration_file"] == CALIBRATION_FILE
    assert meta["non_behavioural_keys"] == list(NON_BEHAVIOURAL_KEYS)
