"""paper_tables.py --protocol v2 with committed weights (benchmarks/committed_policies.py), over two sessions.
The first trains FA-RDP's Stage 1 (for Consistency) and hands it over as committed weights; the second, whose
run folders are new, starts FA-RDP's run from them, calibrates tau on the calibration block, exports FA-RDP and
evaluates its cell (and HF alone's) from the exported folder, so that `fardp eval --policy FOLDER` gives the
committed cell's trials back. Tiny runs on a real sim task."""
import json

import numpy as np
import pytest
import torch

from benchmarks import committed_policies, paper_tables
from fardp.cli import main as cli_main
from fardp.records import load_trials
from fardp.eval.trial_rows import read_cell
from fardp.pipeline import stage_done
from fardp.rundir import load

TASK = "dual_button_press"
TINY = ["stage1.optim.threads=1", "stage2.optim.threads=1", "stage3.optim.threads=1", "stage1.optim.steps=24",
        "stage1.optim.batch_size=8", "stage1.optim.lr=2e-3", "stage2.optim.steps=10", "stage3.optim.steps=16",
        "stage3.optim.batch_size=8", "stage3.optim.lr=1e-3"]


def _tables(tmp_path, out, methods, *extra):
    return paper_tables.main(["--protocol", "v2", "--preset", "tiny", "--trials", "2", "--demos", "4",
                              "--tasks", TASK, "--methods", *methods, "--out", str(tmp_path / out),
                              "--results", str(tmp_path / f"{out}.json"), "--weights", str(tmp_path / "weights"),
                              "--calib-taus", "2.5,5", "--calib-trials", "2", *extra, *TINY])


def _ema(path):
    return load(path)["state"]["ema"]["model"]


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("campaign")
    weights = tmp / "weights" / TASK
    assert _tables(tmp, "first", ["consistency"]) == 0  # trains FA-RDP's Stage 1 only
    seen = {"handover_after_first": (weights / committed_policies.HANDOVER / "manifest.json").exists(),
            "fardp_after_first": (weights / "fardp").exists(),
            "handover_stage1": _ema(weights / committed_policies.HANDOVER / "stage1" / "stage1.pt")}
    # a run on other demos is refused the hand-over
    with pytest.raises(committed_policies.WeightsConflict, match="one demo set"):
        committed_policies.seed_stage1(tmp / "elsewhere", tmp / "weights", TASK, demos_hash="0" * 64)
    # the next session: new run folders; FA-RDP's run starts from the committed Stage 1
    assert _tables(tmp, "second", ["fardp", "hf_alone"], "--stage1-from", str(tmp / "weights")) == 0
    return tmp, seen


@pytest.mark.slow
def test_fardps_stage1_is_handed_over_and_the_next_session_starts_from_it(campaign):
    tmp, seen = campaign
    assert seen["handover_after_first"] and not seen["fardp_after_first"]
    done = stage_done(tmp / "second" / TASK / "fardp", "stage1")
    assert done["from_weights"].endswith(f"{TASK}/{committed_policies.HANDOVER}")
    final = _ema(tmp / "weights" / TASK / "fardp" / "stage1" / "stage1.pt")
    assert all(torch.equal(final[k], v) for k, v in seen["handover_stage1"].items())  # the very same network
    # FA-RDP's folder holds that Stage 1 now: the hand-over is retired
    assert not (tmp / "weights" / TASK / committed_policies.HANDOVER).exists()


@pytest.mark.slow
def test_fardps_tau_is_calibrated_on_the_calibration_block_and_recorded(campaign):
    tmp, _ = campaign
    row = json.loads((tmp / "second.json").read_text())["results"]["fardp"][TASK]
    cal = row["calibration"]
    assert cal["seeds"] == [20000, 20001] and [r["tau"] for r in cal["sweep"]] == [2.5, 5.0]
    assert row["tau"] in (2.5, 5.0)
    folder = tmp / "weights" / TASK / "fardp"
    stored = json.loads((folder / "calibration.json").read_text())
    assert stored["tau"] == row["tau"] and stored["seeds"] == [20000, 20001]
    assert "calibration.json" in json.loads((folder / "manifest.json").read_text())["files"]
    header, _ = read_cell(tmp / row["trials_file"])
    assert header["tau"] == row["tau"] and header["calibration"] == cal


@pytest.mark.slow
def test_a_committed_cell_is_reproduced_trial_for_trial_by_fardp_eval_on_its_folder(campaign, tmp_path):
    tmp, _ = campaign
    results = json.loads((tmp / "second.json").read_text())["results"]
    cell = results["fardp"][TASK]
    assert cell["policy"].endswith(f"weights/{TASK}/fardp")
    assert results["hf_alone"][TASK]["policy"] == cell["policy"]  # evaluated from FA-RDP's folder too
    _, trials = read_cell(tmp / cell["trials_file"])
    # the bare command of the issue: the folder's manifest says its cells were charged from the latency profile
    assert json.loads((tmp / cell["policy"] / "manifest.json").read_text())["eval_latency"] == "profile"
    assert cli_main(["eval", "--policy", cell["policy"], "--task", TASK, "--trials", "2", "--seed-start", "30000",
                     "--out", str(tmp_path), "--quiet"]) == 0
    again = sorted(load_trials(tmp_path), key=lambda t: t.seed)
    assert [(t.seed, t.outcome == "success", t.failure_category) for t in again] == \
        [(t["seed"], t["success"], t["failure_category"]) for t in trials]
    # charged as the cell was (a draw from the profile per call), not this machine's wall clock
    assert [float(np.median(t.traces["latency_s"].values)) * 1e3 for t in again] == \
        pytest.approx([t["latency_charged_median_ms"] for t in trials])


def test_a_folder_of_other_weights_is_never_overwritten(tmp_path):
    dest = tmp_path / "w"
    dest.mkdir()
    (dest / "manifest.json").write_text(json.dumps({"format": "fardp-weights-1", "method": "fardp",
                                                    "source": {"run": "elsewhere", "checkpoints": {}}}))
    run = tmp_path / "run"
    (run / "stage1").mkdir(parents=True)
    with pytest.raises(committed_policies.WeightsConflict, match="another run"):
        committed_policies.export(run, dest, "fardp")


@pytest.mark.slow
def test_a_wider_tau_grid_sweeps_only_the_new_thresholds_of_the_same_weights(campaign, monkeypatch):
    """The calibration of a run is extended, not redone: the thresholds it measured on these seeds from these
    weights are kept; once the run's checkpoints change, everything is swept again."""
    from fardp.commands import calibrate as calibrate_cmd
    from fardp.eval.latency import parse_latency
    from fardp.seeds import CALIBRATION

    tmp, _ = campaign
    run = tmp / "second" / TASK / "fardp"
    before = {r["tau"]: r for r in json.loads((run / "calibration.json").read_text())["sweep"]}
    swept, real = [], calibrate_cmd.sweep

    def counting(run_dir, task, taus, seeds, latency, progress=True):
        swept.append(list(taus))
        return real(run_dir, task, taus, seeds, latency, progress=progress)

    monkeypatch.setattr(calibrate_cmd, "sweep", counting)
    seeds, latency = CALIBRATION.seeds(2), parse_latency("profile")
    wider = committed_policies.calibrate(run, TASK, [2.5, 5.0, 12.0], seeds, latency)
    assert swept == [[12.0]]
    assert [r["tau"] for r in wider["sweep"]] == [2.5, 5.0, 12.0] and wider["reused"] == [2.5, 5.0]
    assert all(wider["sweep"][i] == before[t] for i, t in enumerate([2.5, 5.0]))
    assert committed_policies.calibrate(run, TASK, [2.5, 5.0, 12.0], seeds, latency) == wider and len(swept) == 1
    # a calibration of other weights (the run's checkpoints were retrained since): nothing of it is kept
    stored = json.loads((run / "calibration.json").read_text())
    stored["sources"] = {k: "0" * 64 for k in stored["sources"]}
    (run / "calibration.json").write_text(json.dumps(stored))
    committed_policies.calibrate(run, TASK, [2.5, 5.0, 12.0], seeds, latency)
    assert swept[-1] == [2.5, 5.0, 12.0]
