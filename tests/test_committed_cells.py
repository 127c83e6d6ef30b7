"""The committed re-test (benchmarks/results/retest_v4.json, issue 21): every row evaluated from a committed weights
folder is given back, trial for trial, by the bare `fardp eval --policy FOLDER` on the final block's first seeds.
This runs the real committed policies (not tiny ones), so it fails if a folder, its calibrated tau, the latency
profile or the simulator drifts from what made the cells."""
import json
from pathlib import Path

import pytest

from fardp.cli import main as cli_main
from fardp.records import load_trials
from fardp.eval.trial_rows import read_cell

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
TRIALS = 2  # per folder: enough to catch a drift, cheap enough for the default suite


def _cells_of_their_own_folder():
    """(method, task, row) for the rows whose policy folder is that method's own (HF alone and HF-distilled alone
    are evaluated from FA-RDP's folder with another mode, which the bare command does not select)."""
    rows = json.loads((RESULTS / "retest_v4.json").read_text())["results"]
    for method, per_task in sorted(rows.items()):
        for task, row in sorted(per_task.items()):
            policy = row.get("policy")
            if policy and json.loads((ROOT / policy / "manifest.json").read_text())["method"] == method:
                yield pytest.param(method, task, row, id=f"{task}-{method}")


def test_the_re_test_has_committed_folders_for_fardp_and_implicit_rdp():
    own = {(p.values[0], p.values[1]) for p in _cells_of_their_own_folder()}
    assert {m for m, _ in own} == {"fardp", "implicit_rdp"}
    assert ("fardp", "dual_switch_toggle") in own  # the named command


@pytest.mark.slow
@pytest.mark.parametrize("method,task,row", list(_cells_of_their_own_folder()))
def test_a_committed_cell_is_given_back_by_fardp_eval_on_its_committed_folder(method, task, row, tmp_path):
    _, committed = read_cell(RESULTS / row["trials_file"])
    committed = sorted(committed, key=lambda t: t["seed"])
    first = row["seeds"][0]
    assert committed[0]["seed"] == first
    assert cli_main(["eval", "--policy", str(ROOT / row["policy"]), "--task", task, "--trials", str(TRIALS),
                     "--seed-start", str(first), "--out", str(tmp_path), "--quiet"]) == 0
    again = sorted(load_trials(tmp_path), key=lambda t: t.seed)
    fields = lambda t: (t["seed"], t["success"], t["failure_category"], t["lane"])  # noqa: E731
    assert [(t.seed, t.outcome == "success", t.failure_category, t.lane) for t in again] == \
        [fields(t) for t in committed[:TRIALS]]


REPLICATES = RESULTS / "replicates_v1"


def _replicate_cells():
    """(network folder, cell) of every cell the replicate campaign committed: a lab's cell
    (``fardp-lab campaign export-cells --weights``: <task>/<row>/train_seed_<k>/<block>.jsonl) comes from
    weights/<task>/<the row that trains its network>/train_seed_<k>/; a cell ``fardp eval --cell`` made names the
    folder it ran (the re-test's seed-0 networks)."""
    from benchmarks.replicates_report import SPEC
    from fardp.campaign.spec import load_spec

    spec = load_spec(SPEC)
    for cell in sorted(REPLICATES.glob("*/*/train_seed_*/*.jsonl")):
        task, row, seed = cell.parts[-4:-1]
        header = json.loads(cell.open().readline())["header"]
        folder = ROOT / header["policy"] if header.get("policy") else REPLICATES / "weights" / task / spec.owner(row) / seed
        yield pytest.param(folder, cell, id=f"{task}-{row}-{seed}-{cell.stem}")


def test_every_committed_replicate_network_has_cells_and_every_cell_a_network():
    networks = {p.values[0] for p in _replicate_cells()}
    committed = {m.parent for m in (REPLICATES / "weights").glob("*/*/train_seed_*/manifest.json")}
    assert committed and committed <= networks  # no network committed without the cells it made
    assert all((f / "manifest.json").is_file() for f in networks)


def test_every_cell_of_the_replicate_campaign_is_committed_in_its_folder_naming_its_training_seed():
    """Issue 42's cells: every (row, task, training seed, block) of campaigns/replicates_v1.yaml is a committed
    per-trial JSONL under its folder, 100 trials, the header naming the commit that evaluated it and every trial line
    its row and training seed; the seed-0 final cells taken from the re-test are its trials unchanged."""
    from benchmarks import seed0_cells
    from benchmarks.replicates_report import SPEC
    from fardp.campaign.spec import load_spec

    spec = load_spec(SPEC)
    for row in spec.rows:
        for task in spec.tasks:
            for seed in spec.train_seeds:
                for block, b in spec.blocks.items():
                    cell = REPLICATES / task / row / f"train_seed_{seed}" / f"{block}.jsonl"
                    header, lines = read_cell(cell)
                    assert header["row"] == row and header["train_seed"] == seed and header["commit"], cell
                    assert [t["seed"] for t in lines] == list(range(b.start, b.start + b.trials)), cell
                    assert all(t["row"] == row and t["train_seed"] == seed for t in lines), cell
    assert seed0_cells.main(["--check"]) == 0


@pytest.mark.slow
@pytest.mark.parametrize("folder,cell", list(_replicate_cells()))
def test_a_replicate_cell_is_given_back_by_its_network(folder, cell, tmp_path, monkeypatch):
    """Each cell's first trial from the network that made it, with the row's method (HF alone and HF-distilled
    alone act with FA-RDP's network in their mode). The lab ran each cell's policy on one intra-op thread (its
    worker had one core): so does the replay. A row outside the spec's float16_rows (RDP) ran its float32
    checkpoints, and its committed weights are their float16 export: they give back most trials, not all (860 of
    RDP's 900 final trials, docs/notebook/2026-12-24-replicates-rdp.md), and this checks the first one."""
    monkeypatch.setenv("FARDP_THREADS", "1")
    header, committed = read_cell(cell)
    committed = sorted(committed, key=lambda t: t["seed"])
    assert cli_main(["eval", "--policy", str(folder), "--method", header["method"], "--task", header["task"],
                     "--trials", "1", "--seed-start", str(committed[0]["seed"]), "--out", str(tmp_path),
                     "--quiet"]) == 0
    again = sorted(load_trials(tmp_path), key=lambda t: t.seed)
    fields = lambda t: (t["seed"], t["success"], t["failure_category"], t["lane"])  # noqa: E731
    assert [(t.seed, t.outcome == "success", t.failure_category, t.lane) for t in again] == \
        [fields(t) for t in committed[:1]]


# The networks behind the verdicts at float16: the re-test's FA-RDP and ImplicitRDP folders and the replicate
# campaign's other networks, 27 in all once it is complete (9 FA-RDP at 3.8 MB, 9 ImplicitRDP at 1.9 MB, 9 RDP at
# 2.4 MB: 73 MB, 69.6 MiB). docs/benchmarks.md#committed-policies says why the budget is this and not 60 MB.
WEIGHTS_BUDGET = 75 * 2**20
METADATA_PER_FILE = 64 * 2**10  # config, normaliser statistics, kwargs: 8-30 KB measured


def _tensors(obj):
    import torch

    if isinstance(obj, torch.Tensor):
        yield obj
    elif isinstance(obj, dict):
        for v in obj.values():
            yield from _tensors(v)
    elif isinstance(obj, (list, tuple)):
        for v in obj:
            yield from _tensors(v)


def _committed_networks():
    folders = [m.parent for m in (ROOT / "benchmarks" / "checkpoints").glob("*/*/manifest.json")]
    return folders + [m.parent for m in (REPLICATES / "weights").glob("*/*/train_seed_*/manifest.json")]


def test_every_committed_network_fits_the_budget_and_matches_its_manifest():
    """The weights behind the verdicts (the re-test's folders and the replicates'): each checked against its
    manifest, float16, and at most WEIGHTS_BUDGET in all."""
    from fardp.rundir import verify_manifest

    folders = _committed_networks()
    assert sum(p.stat().st_size for f in folders for p in f.rglob("*") if p.is_file()) <= WEIGHTS_BUDGET
    for folder in folders:
        assert verify_manifest(folder)["dtype"].startswith("float16")


def test_a_committed_checkpoint_holds_float16_tensors_and_little_else():
    """What keeps the budget honest per network: every tensor of every committed checkpoint is float16 and the
    file is those tensors plus a little metadata (no float32 copy, optimiser state or training target)."""
    import torch

    files = [p for f in _committed_networks() for p in f.rglob("*.pt")]
    assert files
    for path in files:
        tensors = list(_tensors(torch.load(path, map_location="cpu", weights_only=True)))
        assert {t.dtype for t in tensors} == {torch.float16}, path
        assert path.stat().st_size - sum(t.numel() * t.element_size() for t in tensors) <= METADATA_PER_FILE, path


# Trainings carried unfinished from one lab to the next (docs/service/campaigns.md#a-training-that-outlasts-its-lab):
# each holds its running stage's full state (an FA-RDP Stage 1 of cpu-small, float32 with its optimiser and EMA:
# 14.8 MB); two at a time at most, and only while their cells are missing.
UNFINISHED_BUDGET = 32 * 2**20


def test_committed_unfinished_trainings_are_whole_few_and_still_needed():
    from backend.artifacts.store import sha256_of
    from backend.campaigns import carried
    from backend.campaigns.cells import cell_path
    from fardp.campaign.spec import load_spec

    spec = load_spec(ROOT / "campaigns" / "replicates_v1.yaml")
    runs = carried.folders(REPLICATES)
    assert sum(p.stat().st_size for r in runs for p in r.rglob("*") if p.is_file()) <= UNFINISHED_BUDGET
    for run in runs:
        m = carried.manifest_of(run)
        files = {p.relative_to(run).as_posix(): p for p in run.rglob("*") if p.is_file() and p.name != carried.MANIFEST}
        assert sorted(files) == sorted(m["files"]), run
        assert all(sha256_of(files[rel]) == sha for rel, sha in m["files"].items()), run
        assert m["campaign"] == spec.name and run == carried.unfinished_path(REPLICATES, m["task"], m["row"], m["train_seed"])
        cells = [cell_path(REPLICATES, m["task"], row, m["train_seed"], block) for row in spec.rows
                 if spec.owner(row) == m["row"] for block in spec.blocks]
        assert not all(c.is_file() for c in cells), f"{run}: its training's cells are all in; export-cells drops it"
