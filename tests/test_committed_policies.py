"""paper_tables.py --protocol v2 with committed weights (benchmarks/committed_policies.py): FA-RDP's tau is
calibrated on the calibration block, FA-RDP and ImplicitRDP are exported and their cells evaluated from the
exported folders (so `fardp eval --policy FOLDER` gives the committed cell's trials back), and a later session
starts FA-RDP's run from the committed Stage 1 instead of training it again. Tiny runs on a real sim task."""
import json

import pytest

from benchmarks import committed_policies, paper_tables
from fardp.cli import main as cli_main
from fardp.eval.records import load_trials
from fardp.eval.trial_rows import read_cell
from fardp.pipeline import stage_done

TASK = "dual_button_press"
TINY = ["stage1.optim.threads=1", "stage2.optim.threads=1", "stage3.optim.threads=1", "stage1.optim.steps=24",
        "stage1.optim.batch_size=8", "stage1.optim.lr=2e-3", "stage2.optim.steps=10", "stage3.optim.steps=16",
        "stage3.optim.batch_size=8", "stage3.optim.lr=1e-3",
        "baselines.implicit_rdp.ddim_steps=3"]


def _tables(tmp_path, out, methods, *extra):
    return paper_tables.main(["--protocol", "v2", "--preset", "tiny", "--trials", "2", "--demos", "4",
                              "--tasks", TASK, "--methods", *methods, "--out", str(tmp_path / out),
                              "--results", str(tmp_path / f"{out}.json"), "--weights", str(tmp_path / "weights"),
                              "--calib-taus", "2.5,5", "--calib-trials", "2", *extra, *TINY])


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("campaign")
    assert _tables(tmp, "first", ["fardp", "hf_alone"]) == 0  # ImplicitRDP's folder is made the same way
    return tmp


@pytest.mark.slow
def test_fardps_tau_is_calibrated_on_the_calibration_block_and_recorded(campaign):
    row = json.loads((campaign / "first.json").read_text())["results"]["fardp"][TASK]
    cal = row["calibration"]
    assert cal["seeds"] == [20000, 20001] and [r["tau"] for r in cal["sweep"]] == [2.5, 5.0]
    assert row["tau"] in (2.5, 5.0)
    folder = campaign / "weights" / TASK / "fardp"
    stored = json.loads((folder / "calibration.json").read_text())
    assert stored["tau"] == row["tau"] and stored["seeds"] == [20000, 20001]
    assert "calibration.json" in json.loads((folder / "manifest.json").read_text())["files"]
    header, _ = read_cell(campaign / row["trials_file"])
    assert header["tau"] == row["tau"] and header["calibration"] == cal


@pytest.mark.slow
def test_a_committed_cell_is_reproduced_trial_for_trial_by_fardp_eval_on_its_folder(campaign, tmp_path):
    cell = json.loads((campaign / "first.json").read_text())["results"]["fardp"][TASK]
    assert cell["policy"].endswith(f"weights/{TASK}/fardp")
    _, trials = read_cell(campaign / cell["trials_file"])
    assert cli_main(["eval", "--policy", cell["policy"], "--task", TASK, "--trials", "2", "--seed-start", "30000",
                     "--latency", "profile", "--out", str(tmp_path), "--quiet"]) == 0
    again = sorted(load_trials(tmp_path), key=lambda t: t.seed)
    assert [(t.seed, t.outcome == "success", t.failure_category) for t in again] == \
        [(t["seed"], t["success"], t["failure_category"]) for t in trials]


@pytest.mark.slow
def test_the_rows_evaluated_from_fardps_run_use_its_committed_folder_and_the_handover_is_retired(campaign):
    results = json.loads((campaign / "first.json").read_text())["results"]
    assert results["hf_alone"][TASK]["policy"] == results["fardp"][TASK]["policy"]
    assert not (campaign / "weights" / TASK / committed_policies.HANDOVER).exists()


@pytest.mark.slow
def test_a_later_session_starts_fardps_run_from_the_committed_stage1(campaign):
    # a fresh benchmark folder (the first session's runs are gone); Consistency distils FA-RDP's Stage 1
    assert _tables(campaign, "second", ["consistency"], "--stage1-from", str(campaign / "weights")) == 0
    done = stage_done(campaign / "second" / TASK / "fardp", "stage1")
    assert done["from_weights"].endswith(f"weights/{TASK}/fardp")
    assert json.loads((campaign / "second.json").read_text())["results"]["consistency"][TASK]["n"] == 2


def test_a_folder_of_other_weights_is_never_overwritten(tmp_path):
    dest = tmp_path / "w"
    dest.mkdir()
    (dest / "manifest.json").write_text(json.dumps({"format": "fardp-weights-1", "method": "fardp",
                                                    "source": {"run": "elsewhere", "checkpoints": {}}}))
    run = tmp_path / "run"
    (run / "stage1").mkdir(parents=True)
    with pytest.raises(committed_policies.WeightsConflict, match="another run"):
        committed_policies.export(run, dest, "fardp")
