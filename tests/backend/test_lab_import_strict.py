"""Issue 43: ``fardp-lab import-results`` is strict. A string or number is no boolean, the same trials are not
imported twice under two experiment names, a ``trials_file`` stays inside its results file's folder, a malformed
file is a one-line error naming the file, line and field (never a traceback), and a refused import leaves
nothing behind."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from backend.cli import main
from lab_helpers import Lab

REPO = Path(__file__).resolve().parents[2]
DEMO = REPO / "benchmarks" / "studies" / "results" / "protocol_v2_switch_demo"
HEADER = {"task": "dual_switch_toggle", "method": "fardp", "config": {"eval": {"trials": 3}}}


@pytest.fixture(autouse=True)
def _own_data_dir_env(monkeypatch):
    monkeypatch.setenv("FARDP_DATA_DIR", "")
    monkeypatch.delenv("FARDP_DATA_DIR")
    yield
    from backend.settings import get_settings

    get_settings.cache_clear()


def _cell(path: Path, *lines, header=HEADER) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    text = [json.dumps({"header": header})] + [x if isinstance(x, str) else json.dumps(x) for x in lines]
    path.write_text("\n".join(text) + "\n")
    return path


def _import(target, data, *extra) -> tuple[int, str, str]:
    import io
    from contextlib import redirect_stderr, redirect_stdout

    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main(["import-results", str(target), "--data-dir", str(data), "--create", *extra])
    return code, out.getvalue(), err.getvalue()


def _refusal(err: str) -> str:
    assert "Traceback" not in err and "Error:" not in err.replace("CellFormatError", ""), err
    lines = [x for x in err.splitlines() if x.startswith("fardp-lab import-results:")]
    assert len(lines) == 1, err
    return lines[0]


def _stored(data: Path) -> tuple[int, int]:
    """(experiments, trials) in the lab's database."""
    from sqlalchemy import create_engine, text

    db = data / "lab.sqlite"
    if not db.exists():
        return 0, 0
    engine = create_engine(f"sqlite:///{db}")
    with engine.connect() as c:
        got = c.execute(text("SELECT count(*) FROM experiments")).scalar(), \
            c.execute(text("SELECT count(*) FROM trials")).scalar()
    engine.dispose()
    return got


@pytest.mark.parametrize("value", ["false", "0", "true", "", 0, 1, None, [], {"v": False}])
def test_success_must_be_a_json_boolean(tmp_path, value):
    cell = _cell(tmp_path / "camp" / "dual_switch_toggle" / "fardp.jsonl",
                 {"seed": 1, "success": True}, {"seed": 2, "success": value})
    code, _, err = _import(tmp_path / "camp", tmp_path / "lab")
    assert code == 2
    line = _refusal(err)
    assert str(cell) in line and "line 3" in line and "'success'" in line and "true or false" in line
    assert _stored(tmp_path / "lab") == (0, 0)  # the good line before it was not kept either


def test_real_booleans_count_as_they_say(tmp_path):
    _cell(tmp_path / "camp" / "dual_switch_toggle" / "fardp.jsonl",
          {"seed": 1, "success": True}, {"seed": 2, "success": False, "failure_category": "timeout"})
    code, out, err = _import(tmp_path / "camp", tmp_path / "lab")
    assert code == 0, err
    assert "1/2 successes" in out


@pytest.mark.parametrize("line,field,line_no", [
    ('{"seed": 1, "success": tru', None, 3),  # not JSON
    ("[1, 2]", None, 3),  # JSON, not an object
    ('{"seed": "7", "success": true}', "seed", 3),
    (json.dumps({"seed": 2**70, "success": True}), "seed", 3),
    ('{"seed": 1' + "1" * 5000 + ', "success": true}', None, 3),  # past the int-string limit
    (json.dumps({"seed": 3, "success": True, "duration_s": "long"}), "duration_s", 3),
    (json.dumps({"seed": 3, "success": True, "lane": 4}), "lane", 3),
    ('{"seed": 3, "success": true, "tau": NaN}', "tau", 3),
    (json.dumps({"success": True}), "seed", 3),
])
def test_a_malformed_line_is_one_line_naming_file_line_and_field(tmp_path, line, field, line_no):
    cell = _cell(tmp_path / "camp" / "dual_switch_toggle" / "fardp.jsonl", {"seed": 1, "success": True}, line)
    code, _, err = _import(tmp_path / "camp", tmp_path / "lab")
    assert code == 2
    msg = _refusal(err)
    assert str(cell) in msg and f"line {line_no}" in msg, msg
    if field:
        assert f"'{field}'" in msg, msg
    assert len(msg) < 400 and "1111111111" not in msg
    assert _stored(tmp_path / "lab") == (0, 0)


def test_a_malformed_header_or_results_file_names_what_is_wrong(tmp_path):
    _cell(tmp_path / "a" / "dual_switch_toggle" / "fardp.jsonl", {"seed": 1, "success": True},
          header={"task": "dual_switch_toggle", "method": "fardp", "config": [1, 2]})
    code, _, err = _import(tmp_path / "a", tmp_path / "lab")
    assert code == 2 and "header.config" in _refusal(err)
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "x.jsonl").write_text('{"header": [1]}\n')
    code, _, err = _import(tmp_path / "b", tmp_path / "lab")
    assert code == 2 and "line 1" in _refusal(err) and "'header'" in _refusal(err)
    for text in ("[]", '{"results": [1]}', '{"results": {"fardp": 3}}', "{\n\n  nope"):
        results = tmp_path / "r.json"
        results.write_text(text)
        code, _, err = _import(results, tmp_path / "lab")
        assert code == 2 and str(results) in _refusal(err), (text, err)
    assert "line 3" in _refusal(err)  # the JSON error's own line, not the line of the file's start
    # an unknown method in the header: the ingest's refusal, named by file and line
    _cell(tmp_path / "c" / "dual_switch_toggle" / "fardp.jsonl", {"seed": 1, "success": True},
          header={"task": "dual_switch_toggle", "method": "not_a_method"})
    code, _, err = _import(tmp_path / "c", tmp_path / "lab")
    assert code == 2 and "method" in _refusal(err) and "line 2" in _refusal(err)
    assert _stored(tmp_path / "lab") == (0, 0)


def test_a_second_bad_cell_leaves_nothing_of_the_first(tmp_path):
    _cell(tmp_path / "camp" / "dual_switch_toggle" / "a.jsonl", *[{"seed": i, "success": True} for i in range(5)])
    _cell(tmp_path / "camp" / "dual_switch_toggle" / "b.jsonl", {"seed": 1, "success": "yes"})
    code, _, err = _import(tmp_path / "camp", tmp_path / "lab")
    assert code == 2 and "b.jsonl" in _refusal(err)
    assert _stored(tmp_path / "lab") == (0, 0)


def _results(folder: Path, trials_file: str) -> Path:
    path = folder / "results.json"
    path.write_text(json.dumps({"results": {"fardp": {"dual_switch_toggle": {"k": 1, "n": 1,
                                                                           "trials_file": trials_file}}}}))
    return path


def test_a_trials_file_must_stay_inside_the_results_folder(tmp_path):
    outside = _cell(tmp_path / "elsewhere" / "dual_switch_toggle" / "fardp.jsonl", {"seed": 1, "success": True})
    folder = tmp_path / "campaign"
    folder.mkdir()
    (folder / "linked").symlink_to(outside.parent, target_is_directory=True)
    for trials_file in ("../elsewhere/dual_switch_toggle/fardp.jsonl", "../../../../../../etc/passwd",
                        "/etc/passwd", str(outside), "linked/fardp.jsonl", "results/../../elsewhere/x.jsonl",
                        "inside/notes.txt"):
        code, _, err = _import(_results(folder, trials_file), tmp_path / "lab")
        assert code == 2, trials_file
        msg = _refusal(err)
        assert "trials_file" in msg and "root:" not in msg, msg
    assert _stored(tmp_path / "lab") == (0, 0)
    _cell(folder / "inside" / "fardp.jsonl", {"seed": 1, "success": True})  # inside: imported
    code, out, err = _import(_results(folder, "inside/fardp.jsonl"), tmp_path / "lab")
    assert code == 0, err


def test_the_same_trials_are_not_imported_again_under_another_name(tmp_path):
    data = tmp_path / "lab"
    code, out, err = _import(DEMO, data, "--experiment", "first")
    assert code == 0, err
    before = _stored(data)
    code, _, err = _import(DEMO, data, "--experiment", "second")
    assert code == 2
    msg = _refusal(err)
    assert "'first'" in msg and "already imported" in msg and "twice" in msg
    assert _stored(data) == before  # 200 trials, one experiment: the summary counts each once
    code, out, err = _import(DEMO, data, "--experiment", "first")  # into the experiment that holds them: a no-op
    assert code == 0 and "0 new" in out
    lab = Lab(f"sqlite:///{data / 'lab.sqlite'}", tmp_path / "api")
    rows = lab.get("/results/groups?group_by=method,task&source=sim").json()["rows"]
    assert sum(r["n"] for r in rows) == before[1]
