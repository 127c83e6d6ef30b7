"""The committed physics-shift table (benchmarks/results/physics_shift_v1/, docs/physics_shift.md): its block is
what the report script writes from the committed JSONL, every trial line says what ran (its shift, the parameters
it drew, inside the interval of that shift, its training seed and commit), the two shifts of a row ran the same
seeds, and `fardp eval` on the committed folder gives back the first trials of every cell."""
import json
from pathlib import Path

import pytest

from benchmarks import physics_shift_table as table
from fardp.cli import main as cli_main
from fardp.eval.trial_rows import read_cell
from fardp.records import load_trials
from fardp.seeds import CONFIRMATION
from fardp.sim.physics_shift import drawn_range
from fardp.sim.tasks import get_task

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "physics_shift.md"
CELLS = sorted(table.RESULTS.glob("*/*.jsonl"))
TRIALS = 2  # per cell: enough to catch a drift


def test_the_doc_block_is_the_report_of_the_committed_cells():
    text = DOC.read_text()
    start, end = text.index(table.BEGIN), text.index(table.END) + len(table.END)
    assert text[start:end] == table.report(table.RESULTS)


def test_there_are_cells_and_each_task_has_all_of_its_cells():
    assert CELLS
    tasks = {p.parent.name for p in CELLS}
    for task in tasks:
        assert {p.name for p in CELLS if p.parent.name == task} == \
            {table.cell_path(table.RESULTS, task, r, s).name for r in table.ROWS for s in table.SHIFTS}


@pytest.mark.parametrize("path", CELLS, ids=[f"{p.parent.name}-{p.stem}" for p in CELLS])
def test_every_trial_line_records_what_ran(path):
    header, rows = read_cell(path)
    shift = header["physics_shift"]
    ranges = get_task(header["task"]).param_ranges
    assert [r["seed"] for r in rows] == CONFIRMATION.seeds(CONFIRMATION.size)
    for r in rows:
        assert r["physics_shift"] == shift and r["row"] == header["row"] and r["task"] == header["task"]
        assert r["train_seed"] == header["train_seed"] and r["commit"] == header["commit"]
        assert r["success"] == (r["outcome"] == "success") and (r["success"] or r["outcome_key"])
        for k, (lo, hi) in ranges.items():
            a, b = drawn_range(lo, hi, shift)
            assert a <= r["params"][k] <= b
    twin = table.cell_path(table.RESULTS, header["task"], header["row"], 0.3 if shift == 0 else 0.0)
    _, other = read_cell(twin)
    assert [r["seed"] for r in other] == [r["seed"] for r in rows]  # paired seed for seed


@pytest.mark.slow
@pytest.mark.parametrize("path", CELLS, ids=[f"{p.parent.name}-{p.stem}" for p in CELLS])
def test_fardp_eval_gives_back_the_first_trials_of_every_cell(path, tmp_path):
    header, rows = read_cell(path)
    assert cli_main(["eval", "--policy", str(ROOT / header["policy"]), "--method", header["method"],
                     "--task", header["task"], "--trials", str(TRIALS), "--seed-start", str(header["seeds"][0]),
                     "--physics-shift", json.dumps(header["physics_shift"]), "--out", str(tmp_path),
                     "--quiet"]) == 0
    again = sorted(load_trials(tmp_path), key=lambda t: t.seed)
    assert [(t.seed, t.outcome == "success", t.failure_category, t.lane, t.info["params"]) for t in again] == \
        [(r["seed"], r["success"], r["failure_category"], r["lane"], r["params"]) for r in rows[:TRIALS]]
