"""benchmarks/results_report.py: docs/results.md's re-test block is read off committed files, and is kept so."""
import json
import shutil
from pathlib import Path

import pytest

from benchmarks import results_report

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"


def test_the_docs_re_test_block_is_what_the_committed_files_give():
    """Every number of the block (and of its chart, docs/img/retest_v4_success.svg) comes from retest_v4.json, its
    JSONL and its compute file: a cell added to the results file without `results_report.py --write
    docs/results.md` fails here."""
    assert results_report.main(["--check", str(ROOT / "docs" / "results.md")]) == 0


def _copy(tmp_path):
    """A copy of the committed results file and the trials of two of its cells, in a folder of its own."""
    data = json.loads((RESULTS / "retest_v4.json").read_text())
    keep = {"implicit_rdp": ["dual_switch_toggle"], "rdp": ["dual_switch_toggle"]}
    data["results"] = {m: {t: data["results"][m][t] for t in ts} for m, ts in keep.items()}
    for m, ts in keep.items():
        for t in ts:
            src = RESULTS / data["results"][m][t]["trials_file"]
            dst = tmp_path / data["results"][m][t]["trials_file"]
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy(src, dst)
    path = tmp_path / "r.json"
    path.write_text(json.dumps(data))
    return path, data


def test_the_block_follows_the_files_and_a_stale_doc_is_named(tmp_path, capsys):
    path, data = _copy(tmp_path)
    doc = tmp_path / "doc.md"
    doc.write_text(f"# r\n\nbefore\n\n{results_report.begin_marker(path)}\n{results_report.END_MARKER}\n\nafter\n")
    assert results_report.main([str(path), "--write", str(doc)]) == 0
    text = doc.read_text()
    assert text.startswith("# r\n\nbefore\n") and text.endswith("\nafter\n")  # only the block is replaced
    assert "| ImplicitRDP | – | 63/100 (53–72%) | – | 63.0%* |" in text
    # failures are counted from the per-trial rows, not copied from the summary
    assert "| Switch | ImplicitRDP | 63/100 | 20 | 8 | 6 | 3 |" in text
    assert "SUPPORTED    Table I: ImplicitRDP > RDP" in text and "Cells still missing:" in text
    assert results_report.main([str(path), "--check", str(doc)]) == 0
    # the chart beside the doc: a dot per cell at its success rate, and a row without cells says so
    from benchmarks.success_chart import _x
    svg = (tmp_path / "img" / "r_success.svg").read_text()
    assert "![Success per row and task" in text and "(img/r_success.svg)" in text
    assert f'<circle cx="{_x(0.63):.1f}"' in svg and "<title>ImplicitRDP, Switch: 63/100</title>" in svg
    assert svg.count("<circle") == 2 + 3 and "no cells yet" in svg  # two cells plus the legend's three
    (tmp_path / "img" / "r_success.svg").unlink()
    assert results_report.main([str(path), "--check", str(doc)]) == 1
    assert results_report.main([str(path), "--write", str(doc)]) == 0
    # one trial's outcome changes in the committed JSONL: the doc is now stale, and says how to fix it
    jsonl = tmp_path / data["results"]["implicit_rdp"]["dual_switch_toggle"]["trials_file"]
    lines = jsonl.read_text().splitlines()
    row = json.loads(lines[1])
    assert row["failure_detail"] == "excess_force"
    row["failure_category"], row["failure_detail"] = "timeout", None
    jsonl.write_text("\n".join([lines[0], json.dumps(row), *lines[2:]]) + "\n")
    assert results_report.main([str(path), "--check", str(doc)]) == 1
    assert "stale" in capsys.readouterr().err
    # the compute file adds what a row's entry does not hold: time measured before a resume joins the training,
    # an estimate of untimed steps has its own column, and its free-text note stays in the file
    (tmp_path / "r_compute.json").write_text(json.dumps(
        {"dual_switch_toggle": {"rdp": {"earlier_s": 3600, "estimated_s": 1800, "note": "free text"}}}))
    assert results_report.main([str(path), "--write", str(doc)]) == 0
    rdp = data["results"]["rdp"]["dual_switch_toggle"]
    hours = (rdp["train_s"] + 3600 + 1800 + rdp["eval_s"]) / 3600
    row = next(ln for ln in doc.read_text().splitlines() if ln.startswith("| Switch | RDP | `"))
    assert f"| {rdp['train_s'] + 3600:,.0f} | 1,800 | {rdp['eval_s']:,.0f} | {hours:.2f} |" in row
    assert "3,600 s timed in an earlier run" in row and "free text" not in row


def test_a_doc_without_the_markers_is_refused_and_left_as_it_was(tmp_path):
    path, _ = _copy(tmp_path)
    doc = tmp_path / "doc.md"
    doc.write_text("# no block here\n")
    with pytest.raises(SystemExit, match="no block opened by"):
        results_report.main([str(path), "--write", str(doc)])
    assert doc.read_text() == "# no block here\n"


def test_failures_are_counted_by_kind_and_a_k_n_only_row_shows_none(tmp_path):
    """Hand-made cells: each failure lands in its own column (an `other` that is not an overload in `other`), a
    row that keeps k/n only gets dashes instead of zero failures, an empty cell draws nothing, and a row that
    names a trials file the folder lacks is refused."""
    header = {"header": {"task": "dual_switch_toggle", "method": "rdp"}}
    trials = [{"seed": 30000 + i, "success": ok, "failure_category": cat, "failure_detail": det, "lane": "left"}
              for i, (ok, cat, det) in enumerate([(True, None, None), (False, "other", "excess_force"),
                                                  (False, "other", "joint_limit"), (False, "timeout", None),
                                                  (False, "knocked_front_block", None)])]
    (tmp_path / "t").mkdir()
    (tmp_path / "t" / "rdp.jsonl").write_text("\n".join(json.dumps(r) for r in [header, *trials]) + "\n")
    cell = {"k": 1, "n": 5, "lanes": {"left": 5}, "trials_file": "t/rdp.jsonl"}
    results = {"rdp": {"dual_switch_toggle": cell}, "dp": {"dual_switch_toggle": {"k": 2, "n": 5}},
               "regression": {"dual_box_flip": {"k": 0, "n": 0}}}
    path = tmp_path / "r.json"
    path.write_text(json.dumps({"protocol": "v2", "results": results}))
    text = results_report.report(path)
    assert "| Switch | RDP | 1/5 | 1 | 1 | 1 | 0 | 1 | 5 / 0 / 0 / 0 | 1 |" in text
    assert "| Switch | DP | 2/5 | – | – | – | – | – |" in text
    assert results_report.success_chart(path).count("<circle") == 3 + 2  # the legend's three, RDP's and DP's cell
    cell["trials_file"] = "t/missing.jsonl"
    path.write_text(json.dumps({"protocol": "v2", "results": results}))
    with pytest.raises(SystemExit, match="missing.jsonl, which is not there"):
        results_report.report(path)
