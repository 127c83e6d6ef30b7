"""Issue 41: the committed re-test imported into the lab shows exactly docs/results.md's generated block: every
cell k/n of Tables I-III and the ablations (a variant such as fardp_eq3 its own row, never pooled with FA-RDP),
in the docs' row and column order, and every verdict line; the compare view pairs each row's own trials; two
trained networks of one config are never one cell silently."""
from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from backend.cli import main
from fardp.eval.tables import cell_text
from fardp.eval.trial_rows import read_cell
from lab_helpers import Lab, trial

REPO = Path(__file__).resolve().parents[2]
RESULTS = REPO / "benchmarks" / "results" / "retest_v4.json"
DOC = REPO / "docs" / "results.md"


@pytest.fixture(autouse=True)
def _own_data_dir_env(monkeypatch):
    monkeypatch.setenv("FARDP_DATA_DIR", "")
    monkeypatch.delenv("FARDP_DATA_DIR")
    yield
    from backend.settings import get_settings

    get_settings.cache_clear()


@pytest.fixture(scope="module")
def imported(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("retest")
    assert main(["import-results", str(RESULTS), "--data-dir", str(tmp / "lab"), "--create"]) == 0
    from backend.settings import get_settings

    get_settings.cache_clear()
    lab = Lab(f"sqlite:///{tmp / 'lab' / 'lab.sqlite'}", tmp / "api")
    (exp,) = lab.get("/experiments").json()["items"]
    lab.data_dir = tmp / "lab"
    return lab, exp["id"]


def _block() -> str:
    text = DOC.read_text()
    start = text.index("<!-- report of benchmarks/results/retest_v4.json")
    return text[start:text.index("<!-- end of report -->", start)]


def _doc_tables() -> dict[str, list[list[str]]]:
    """title -> the rows of its markdown table (label, cells..., pooled), as the block writes them."""
    out, title = {}, None
    for line in _block().splitlines():
        m = re.fullmatch(r"\*\*(Table .*|Ablations .*)\*\*", line)
        if m:
            title = m.group(1)
            out[title] = []
        elif title and line.startswith("| ") and not line.startswith("| row") and not line.startswith("| ---"):
            out[title].append([c.strip() for c in line.strip("|").split("|")][:-1])  # the latency column aside
        elif title and out[title] and not line.startswith("|"):
            title = None
    return out


def test_the_imported_retest_shows_the_docs_cells_rows_apart_in_the_docs_order(imported):
    lab, exp = imported
    body = lab.get(f"/results/tables?experiment_id={exp}").json()
    assert [t["label"] for t in body["tasks"]] == ["Box", "Switch", "Button"]
    got = {}
    for t in body["tables"]:
        rows = []
        for r in t["rows"]:
            cells = [r["cells"][task["name"]] for task in body["tasks"]]
            k, n = sum(c["k"] for c in cells), sum(c["n"] for c in cells)
            rows.append([r["label"], *(cell_text(c["k"], c["n"]) for c in cells), f"{100 * k / n:.1f}%"])
            assert not any(c["mixed_configs"] or c["mixed_train_seeds"] for c in cells), (r["row"], cells)
        got[t["title"]] = rows
    assert got == _doc_tables()
    ablations = next(t for t in body["tables"] if t["id"] == "ablations")
    fardp, eq3 = (next(r for r in ablations["rows"] if r["row"] == x) for x in ("fardp", "fardp_eq3"))
    assert fardp["method"] == eq3["method"] == "fardp"  # one registered method, two rows
    assert [fardp["cells"][t]["k"] for t in ("dual_box_flip", "dual_switch_toggle", "dual_button_press")] == [30, 69, 61]
    # the export and the grouped view name the row too
    export = lab.get(f"/results/tables/export?experiment_id={exp}&format=json").json()
    assert {(r["row"], r["k"]) for r in export if r["task"] == "dual_box_flip" and r["table"] == "ablations"} >= {
        ("fardp", 30), ("fardp_eq3", 5)}
    groups = lab.get(f"/results/groups?experiment_id={exp}&source=sim").json()
    assert groups["group_by"] == ["row", "task", "config_key"]
    box = {g["group"]["row"]: (g["k"], g["n"]) for g in groups["rows"] if g["group"]["task"] == "dual_box_flip"}
    assert box["fardp"] == (30, 100) and box["fardp_eq3"] == (5, 100)


def test_the_imported_retest_gives_every_verdict_line_of_the_docs(imported):
    lab, exp = imported
    body = lab.get(f"/results/verdicts?experiment_id={exp}").json()
    block = _block()
    doc = block[block.index("```\n") + 4:block.index("\n```", block.index("```\n"))]
    assert body["text"] == doc
    assert body["replicates"] == []
    words = {v["claim"]: v["verdict"] for v in body["verdicts"]}
    assert words["Ablation: FA-RDP (Min-SNR) vs FA-RDP (Eq. 3 loss)"] == "supported"
    assert words["Table I: FA-RDP > ImplicitRDP"] == "undecided"


def _outcomes(row: str, task: str) -> dict[int, bool]:
    cell = json.loads(RESULTS.read_text())["results"][row][task]
    return {r["seed"]: r["success"] for r in read_cell(RESULTS.parent / cell["trials_file"])[1]}


def test_the_compare_view_pairs_each_rows_own_trials(imported):
    lab, exp = imported
    data = lab.get(f"/compare?experiments={exp}").json()
    index = {g["row"]: i for i, g in enumerate(data["groups"])}
    assert {"fardp", "fardp_eq3", "consistency"} <= set(index)
    a, b = _outcomes("consistency", "dual_box_flip"), _outcomes("fardp", "dual_box_flip")
    want = (sum(a[s] and not b[s] for s in a), sum(b[s] and not a[s] for s in a))
    assert want == (0, 30)  # by hand from the two cells' JSONL
    ia, ib = index["consistency"], index["fardp"]
    test = next(t for t in data["tests"] if t["task"] == "dual_box_flip" and {t["a"], t["b"]} == {ia, ib})
    only = (test["mcnemar"]["only_a"], test["mcnemar"]["only_b"]) if test["a"] == ia else \
        (test["mcnemar"]["only_b"], test["mcnemar"]["only_a"])
    assert only == want and test["mcnemar"]["n"] == 100  # the pairs it used


def test_two_trainings_of_one_config_are_two_replicates_not_one_cell(sqlite_url, tmp_path):
    lab = Lab(sqlite_url, tmp_path)
    config = {"stage1": {"optim": {"seed": 0, "steps": 10}}, "model": {"d_model": 8}}
    for train_seed, wins in ((0, 3), (1, 1)):
        cfg = json.loads(json.dumps(config))
        cfg["stage1"]["optim"]["seed"] = train_seed
        body = [trial(seed=s, config=cfg, outcome="success" if s < wins else "failure", channels=0) for s in range(4)]
        assert lab.post("/trials/bulk", {"trials": body}).status_code == 201
    (cell,) = [r["cells"]["dual_button_press"] for t in lab.get("/results/tables").json()["tables"] for r in t["rows"]]
    assert (cell["k"], cell["n"], cell["mixed_configs"]) == (4, 8, False)  # one config key: seeds leave it alone
    assert cell["mixed_train_seeds"] and cell["train_seeds"] == [0, 1]  # but two networks: flagged
    split = lab.get("/results/groups?group_by=row,task,train_seed&source=sim").json()["rows"]
    assert [(g["group"]["train_seed"], g["k"], g["n"], g["mixed_train_seeds"]) for g in split] == [
        (0, 3, 4, False), (1, 1, 4, False)]
    verdicts = lab.get("/results/verdicts").json()
    assert verdicts["replicates"] == [{"row": "fardp", "task": "dual_button_press", "train_seeds": [0, 1]}]
    # the compare view gives each network its own group, so seed s of one is never paired with seed s of both
    exp = lab.post("/experiments", {"name": "replicates"}).json()["id"]
    body = [trial(seed=s, experiment_id=exp, info={"row": "fardp", "train_seed": 7}, channels=0) for s in range(2)]
    body += [trial(seed=s, experiment_id=exp, info={"train_seed": 8}, outcome="failure", channels=0)
             for s in range(2)]
    assert lab.post("/trials/bulk", {"trials": body}).status_code == 201
    data = lab.get(f"/compare?experiments={exp}").json()
    assert [(g["row"], g["train_seed"]) for g in data["groups"]] == [("fardp", 7), ("fardp", 8)]
    assert [g["label"] for g in data["groups"]] == ["replicates · fardp · train seed 7", "replicates · fardp · train seed 8"]
    (t,) = data["tests"]
    assert (t["mcnemar"]["n"], t["mcnemar"]["only_a"], t["mcnemar"]["only_b"]) == (2, 2, 0)


def test_the_import_is_a_campaign_whose_cli_tables_and_verdicts_are_the_docs(imported, capsys):
    """retest_v4.json has its spec committed (campaigns/retest_v4.yaml): imported, it is that campaign."""
    lab, exp = imported
    capsys.readouterr()
    assert main(["campaign", "tables", "retest_v4", "--json", "--data-dir", str(lab.data_dir)]) == 0
    cells = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    results = json.loads(RESULTS.read_text())["results"]
    assert sorted((c["row"], c["task"], c["k"], c["n"]) for c in cells) == sorted(
        (row, task, s["k"], s["n"]) for row, per in results.items() for task, s in per.items())
    assert {(c["train_seed"], c["block"]) for c in cells} == {(0, "final")}
    assert main(["campaign", "verdicts", "retest_v4", "--data-dir", str(lab.data_dir)]) == 0
    block = _block()
    doc = block[block.index("```\n") + 4:block.index("\n```", block.index("```\n"))]
    assert capsys.readouterr().out == f"final block\n{doc}\n"
    page = lab.get("/campaigns/retest_v4/tables").json()
    ablations = next(t for t in page["tables"] if t["id"] == "ablations")
    assert [r["row"] for r in ablations["rows"]] == ["implicit_rdp", "wrench_blind", "fardp", "fardp_eq3"]
    st = lab.get("/campaigns/retest_v4").json()
    assert st["counts"] == {"done": 33} and st["status"] == "finished"
    rows = lab.get("/campaigns/retest_v4/trials.jsonl").text.splitlines()
    assert len(rows) == 33 * 100 and {"row", "task", "train_seed", "seed", "success"} <= set(json.loads(rows[0]))


def test_a_cell_made_under_another_protocol_is_refused(tmp_path, capsys):
    data = json.loads(RESULTS.read_text())
    cell = data["results"]["rdp"]["dual_switch_toggle"]
    src = RESULTS.parent / cell["trials_file"]
    header, rows = read_cell(src)
    header["config"]["stage1"]["optim"]["steps"] = 2000  # another budget
    dst = tmp_path / "retest_v4" / "dual_switch_toggle" / "rdp.jsonl"
    dst.parent.mkdir(parents=True)
    dst.write_text("\n".join(json.dumps(x) for x in [{"header": header}, *rows]) + "\n")
    small = {**data, "results": {"rdp": {"dual_switch_toggle": {**cell, "trials_file": "retest_v4/dual_switch_toggle/rdp.jsonl"}}}}
    (tmp_path / "retest_v4.json").write_text(json.dumps(small))
    spec = REPO / "campaigns" / "retest_v4.yaml"
    assert main(["import-results", str(tmp_path / "retest_v4.json"), "--spec", str(spec), "--create", "--data-dir",
                 str(tmp_path / "lab")]) == 2
    assert "made under another protocol" in capsys.readouterr().err


def test_the_retest_rows_a_later_campaign_shares_are_imported_into_it_and_only_those(tmp_path, capsys):
    """replicates_v1 reuses the re-test's networks as training seed 0 of FA-RDP (with HF alone and HF-distilled
    alone) and ImplicitRDP: their final-block cells import into it (--rows); every other cell stays to be run."""
    spec = REPO / "campaigns" / "replicates_v1.yaml"
    lab = tmp_path / "lab"
    shared = "fardp,hf_alone,hf_distilled,implicit_rdp"
    assert main(["import-results", str(RESULTS), "--spec", str(spec), "--rows", shared, "--create",
                 "--data-dir", str(lab)]) == 0
    capsys.readouterr()
    assert main(["campaign", "status", "replicates_v1", "--json", "--data-dir", str(lab)]) == 0
    st = json.loads(capsys.readouterr().out)
    done = {(c["row"], c["task"], c["train_seed"], c["block"]) for c in st["cells"] if c["state"] == "done"}
    assert done == {(r, t, 0, "final") for r in shared.split(",") for t in ("dual_box_flip", "dual_switch_toggle",
                                                                             "dual_button_press")}
    assert st["status"] == "paused" and st["jobs"] == 0  # nothing starts until the spec is submitted
    assert main(["import-results", str(RESULTS), "--spec", str(spec), "--rows", "fardp,nope",
                 "--data-dir", str(lab)]) == 2
    assert "no cells of the row(s) nope" in capsys.readouterr().err
