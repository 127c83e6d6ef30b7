"""Issue 22: ``fardp-lab import-results`` loads a committed re-test results file into a fresh lab as an
experiment; the results then show its tables with the campaign's k/n, and a second import adds nothing."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from backend.cli import main
from backend.config_key import config_key, trial_config_key
from fardp.eval.tables import base_method
from fardp.eval.trial_rows import read_cell
from lab_helpers import Lab

REPO = Path(__file__).resolve().parents[2]
DEMO = REPO / "benchmarks" / "studies" / "results" / "protocol_v2_switch_demo"
HARNESS = REPO / "benchmarks" / "studies" / "results" / "harness_compare_switch"


@pytest.fixture(autouse=True)
def _own_data_dir_env(monkeypatch):
    """--data-dir sets FARDP_DATA_DIR for the process (children inherit it); undo that after each test."""
    monkeypatch.setenv("FARDP_DATA_DIR", "")
    monkeypatch.delenv("FARDP_DATA_DIR")
    yield
    from backend.settings import get_settings

    get_settings.cache_clear()


def _expected(folder: Path) -> dict[str, tuple[int, int]]:
    out = {}
    for f in sorted(folder.rglob("*.jsonl")):
        _, rows = read_cell(f)
        out[f.relative_to(folder).with_suffix("").as_posix()] = (sum(r["success"] for r in rows), len(rows))
    return out


def test_import_a_committed_campaign_into_a_fresh_lab(tmp_path, capsys):
    data = tmp_path / "lab"
    assert main(["import-results", str(DEMO), "--data-dir", str(data), "--create"]) == 0
    out = capsys.readouterr().out
    assert "experiment 'protocol_v2_switch_demo'" in out and "200 new" in out
    lab = Lab(f"sqlite:///{data / 'lab.sqlite'}", tmp_path / "api")
    exp = lab.get("/experiments").json()["items"][0]
    assert exp["name"] == "protocol_v2_switch_demo"
    tables = lab.get(f"/results/tables?experiment_id={exp['id']}").json()
    cells = {r["method"]: r["cells"]["dual_switch_toggle"] for t in tables["tables"] for r in t["rows"]}
    want = _expected(DEMO)
    assert {m: (c["k"], c["n"]) for m, c in cells.items()} == {
        "fardp": want["dual_switch_toggle/fardp"], "implicit_rdp": want["dual_switch_toggle/implicit_rdp"]}
    assert cells["fardp"]["k"] == 19 and cells["fardp"]["n"] == 100
    assert not cells["fardp"]["mixed_configs"]
    # the header is kept: config (hence the config key), demos hash, commit, latency model
    header, rows = read_cell(DEMO / "dual_switch_toggle" / "fardp.jsonl")
    page = lab.get(f"/trials?experiment_id={exp['id']}&method=fardp&sort=id&limit=1").json()["items"][0]
    detail = lab.get(f"/trials/{page['id']}").json()
    # the key is that of what ran: the header's config with the τ the trial recorded (backend.config_key.ran_config)
    assert detail["config"] == header["config"]
    assert detail["config_key"] == trial_config_key(header["config"], {"tau": rows[0]["tau"]})
    assert detail["config_key"] != config_key(header["config"])  # the header leaves runtime.tau to the run
    camp = detail["info"]["campaign"]
    assert (camp["demos_hash"], camp["commit"], camp["latency"]) == (header["demos_hash"], header["commit"],
                                                                     header["latency"])
    assert detail["channels"] == [] and detail["seed"] == rows[0]["seed"] and detail["tau"] == rows[0]["tau"]
    # idempotent: the same file again adds nothing (into the lab that is there now: no --create)
    assert main(["import-results", str(DEMO), "--data-dir", str(data)]) == 0
    assert "0 new" in capsys.readouterr().out
    assert lab.get(f"/trials?experiment_id={exp['id']}").json()["total"] == 200


def test_cells_without_a_config_stay_apart_and_same_named_rows_do_not_collide(tmp_path, capsys):
    data = tmp_path / "lab"
    assert main(["import-results", str(HARNESS), "--data-dir", str(data), "--experiment", "harness", "--create"]) == 0
    lab = Lab(f"sqlite:///{data / 'lab.sqlite'}", tmp_path / "api")
    want = _expected(HARNESS)
    assert lab.get("/trials?limit=1").json()["total"] == sum(n for _, n in want.values())  # 6 cells, no uid clash
    groups = lab.get("/results/groups?group_by=method,task&source=sim").json()["rows"]
    fardp = next(r for r in groups if r["group"]["method"] == "fardp")
    # three harnesses of one method: pooled only with a flag, since each cell's header is its key
    assert fardp["mixed_configs"] and len(fardp["config_keys"]) == 3
    assert fardp["n"] == sum(n for cell, (_, n) in want.items() if cell.startswith("fardp/"))


def test_a_file_that_is_no_campaign_is_refused(tmp_path, capsys):
    bad = tmp_path / "notes.txt"
    bad.write_text("hello")
    assert main(["import-results", str(bad), "--data-dir", str(tmp_path / "lab"), "--create"]) == 2
    assert "not a campaign cell" in capsys.readouterr().err
    cell = tmp_path / "camp" / "dual_switch_toggle" / "fardp.jsonl"
    cell.parent.mkdir(parents=True)
    cell.write_text(json.dumps({"header": {"task": "dual_switch_toggle", "method": "not_a_method"}}) + "\n"
                    + json.dumps({"seed": 1, "success": True}) + "\n")
    assert main(["import-results", str(cell.parent.parent), "--data-dir", str(tmp_path / "lab"), "--create"]) == 2
    assert "method" in capsys.readouterr().err


def test_a_results_file_brings_the_rows_it_carried_over_from_other_files(tmp_path, capsys):
    """retest_v4.json keeps the box's and the switch's FA-RDP rows in retest_v2/ and retest_v3/ (carried over from
    the files they were made for).
    Imported by its results file, the experiment has every row of the file with the file's own k/n, FA-RDP's
    included, not only the cells under retest_v4/."""
    results = REPO / "benchmarks" / "results" / "retest_v4.json"
    rows = json.loads(results.read_text())["results"]
    cells = {(t, m): s for m, per in rows.items() for t, s in per.items() if s.get("trials_file")}
    assert any(not s["trials_file"].startswith("retest_v4/") for s in cells.values())  # the case under test
    # a variant row (fardp_eq3) is its registered method with other overrides, and is stored under that method
    want = sorted((t, base_method(m), s["k"], s["n"]) for (t, m), s in cells.items())
    assert len({(t, m) for t, m, _, _ in want}) < len(want)  # a variant shares its method with its base row
    data = tmp_path / "lab"
    assert main(["import-results", str(results), "--data-dir", str(data), "--create"]) == 0
    assert "experiment 'retest_v4'" in capsys.readouterr().out
    lab = Lab(f"sqlite:///{data / 'lab.sqlite'}", tmp_path / "api")
    # by config key each row of the file is its own group, with the file's k/n
    groups = lab.get("/results/groups?group_by=method,task,config_key&source=sim").json()["rows"]
    assert sorted((g["group"]["task"], g["group"]["method"], g["k"], g["n"]) for g in groups) == want
    # by method alone a variant pools with its base row, and the group says so by its config keys
    by_method = lab.get("/results/groups?group_by=method,task&source=sim").json()["rows"]
    pooled = {(g["group"]["task"], g["group"]["method"]): g for g in by_method}
    for t, m in {(t, m) for t, m, _, _ in want}:
        mine = [(k, n) for tt, mm, k, n in want if (tt, mm) == (t, m)]
        assert (pooled[(t, m)]["k"], pooled[(t, m)]["n"]) == tuple(map(sum, zip(*mine)))
        assert len(pooled[(t, m)]["config_keys"]) == len(mine)
    # a results file whose row names a trials file that is not there is refused, naming it
    broken = tmp_path / "broken.json"
    broken.write_text(json.dumps({"results": {"fardp": {"dual_box_flip": {"k": 1, "n": 2,
                                                                           "trials_file": "gone/fardp.jsonl"}}}}))
    assert main(["import-results", str(broken), "--data-dir", str(data)]) == 2
    assert "gone/fardp.jsonl, which is not there" in capsys.readouterr().err
