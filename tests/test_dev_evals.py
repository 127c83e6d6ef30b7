"""benchmarks/studies/dev_evals.py: saved development-seed evaluations of one policy become committed files (one JSONL
per evaluation in the tables' per-trial format, and a summary), so that a document can quote them."""
import json

import pytest

from benchmarks.studies import dev_evals
from fardp.config import to_dict
from fardp.eval.trial_rows import read_cell
from fardp.experiment import load_experiment
from fardp.records import TrialRecord
from fardp.rundir import save_atomic


def _trials(folder, outcomes, method="fardp"):
    for seed, (outcome, cat) in enumerate(outcomes, start=10000):
        TrialRecord(task="dual_box_flip", method=method, outcome=outcome, seed=seed, failure_category=cat,
                    info={"tau": 2.5}).save(folder)


def test_each_evaluation_becomes_a_jsonl_and_the_summary_counts_its_failures(tmp_path):
    policy = tmp_path / "weights"
    save_atomic({"config": to_dict(load_experiment("tiny"))}, policy / "stage1" / "stage1.pt")
    _trials(tmp_path / "eval_adaptive", [("success", None), ("failure", "knocked_front_block"),
                                         ("failure", "lost_contact")])
    _trials(tmp_path / "eval_l", [("failure", "timeout"), ("success", None)], method="fardp-l")
    out = tmp_path / "results" / "box_dev"
    assert dev_evals.main([str(policy), str(tmp_path / "eval_adaptive"), str(tmp_path / "eval_l"),
                           "--out", str(out), "--note", "n", "--commit", "abc"]) == 0
    summary = json.loads(out.with_suffix(".json").read_text())
    by = {e["evaluation"]: e for e in summary["evaluations"]}
    assert (by["adaptive"]["k"], by["adaptive"]["n"], by["adaptive"]["knocked_front_block"]) == (1, 3, 1)
    assert by["adaptive"]["failures"] == {"knocked_front_block": 1, "lost_contact": 1}
    assert (by["l"]["k"], by["l"]["n"], by["l"]["method"], by["adaptive"]["tau"]) == (1, 2, "fardp-l", [2.5])
    assert summary["commit"] == "abc" and summary["config"]["model"]
    header, rows = read_cell(out / "adaptive.jsonl")
    assert header["evaluation"] == "adaptive" and [r["seed"] for r in rows] == [10000, 10001, 10002]
    assert [r["success"] for r in rows] == [True, False, False]


def test_an_evaluation_without_trials_is_refused(tmp_path):
    policy = tmp_path / "weights"
    save_atomic({"config": to_dict(load_experiment("tiny"))}, policy / "stage1" / "stage1.pt")
    (tmp_path / "eval_empty").mkdir()
    with pytest.raises(SystemExit, match="no saved trials"):
        dev_evals.main([str(policy), str(tmp_path / "eval_empty"), "--out", str(tmp_path / "o")])
