"""Protocol v2's harness: a latency profile that does not depend on the machine's load, named seed blocks that a
final table cannot leave, and per-trial results kept for every cell."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from fardp.data.windows import Normalizer
from fardp.eval.evaluate import evaluate, sim_config_for
from fardp.eval.latency import DEFAULT_PROFILE, LatencyProfile, ProfileLatency, call_kind, parse_latency
from fardp.seeds import CALIBRATION, DEVELOPMENT, FINAL, block_of, refuse_final
from fardp.experiment import load_experiment
from fardp.policies.common.config import FARDPConfig
from fardp.policies.fardp.model import FARDPModel
from fardp.policies.fardp.runtime import FARDPPolicy
from fardp.policies.registry import method_names

TASK = "dual_switch_toggle"


def test_the_committed_profile_covers_every_registered_method_and_names_its_machine():
    profile = LatencyProfile.load()
    assert profile.path == DEFAULT_PROFILE
    assert set(method_names()) <= set(profile.methods)
    assert profile.data["machine"] and profile.data["commit"]
    fardp = profile.data["methods"]["fardp"]
    assert {"tick_l", "step_l", "tick_h", "step_h"} <= set(fardp)  # FA-RDP is profiled in both modes
    for kinds in profile.data["methods"].values():
        for entry in kinds.values():
            q = entry["quantiles_ms"]
            assert len(q) == 101 and np.all(np.diff(q) >= 0) and q[0] > 0


def test_profile_draws_depend_on_the_seed_and_the_calls_only():
    kinds = {"tick_l": {"quantiles_ms": list(np.linspace(20, 30, 101))},
             "step_l": {"quantiles_ms": list(np.linspace(15, 25, 101))}}
    a, b = ProfileLatency("fardp", kinds), ProfileLatency("fardp", kinds)
    a.reset(30000), b.reset(30000)
    da = [a.seconds(k) for k in ("tick_l", "step_l", "step_l")]
    assert da == [b.seconds(k) for k in ("tick_l", "step_l", "step_l")]
    assert 0.020 <= da[0] <= 0.030 and 0.015 <= da[1] <= 0.025
    b.reset(30001)
    assert b.seconds("tick_l") != da[0]
    assert call_kind({"slow_tick": 1.0, "mode": "h"}) == "tick_h" and call_kind({"mode": "l"}) == "step_l"
    assert parse_latency("profile") == "profile" and parse_latency("0.033") == pytest.approx(0.033)
    with pytest.raises(ValueError, match="latency"):
        parse_latency("fast")
    with pytest.raises(ValueError, match="latency"):
        parse_latency("-1")


def _tiny_policy():
    torch.manual_seed(0)
    cfg = FARDPConfig(d_model=32, n_layers=2, n_heads=2, ffn_mult=2, gru_hidden=16)
    dim = 13  # the switch task's low-dim observation
    z9, o9 = np.zeros(9), np.ones(9)
    nz = Normalizer({"action": {"shift": z9, "scale": o9 * 0.05}, "proprio": {"shift": z9, "scale": o9},
                     "wrench": {"shift": np.zeros(6), "scale": np.ones(6) * 5}, "lowdim": {"shift": np.zeros(dim),
                                                                                          "scale": np.ones(dim)}})
    return FARDPPolicy(FARDPModel(cfg, lowdim_dim=dim), nz, mode_policy="l", ddim_steps=3, seed=0)


def _run(seeds):
    cfg = load_experiment("tiny", [])
    recs = evaluate(_tiny_policy, TASK, seeds, sim_config_for(cfg.sim, "lowdim"), "profile", method="fardp",
                    progress=False)
    return [(r.outcome, r.failure_category, r.duration_s, r.traces["latency_s"].values.tolist(),
             r.traces["measured_latency_s"].values) for r in recs]


def test_a_profile_evaluation_gives_the_same_trials_under_load():
    """Twice the same policy and seeds, the second time with a busy loop on the other core: identical outcomes
    and identical charged latencies (the measured ones differ, and are kept beside them)."""
    seeds = [30000, 30001]
    quiet = _run(seeds)
    busy = subprocess.Popen([sys.executable, "-c", "import time\nt=time.time()\nwhile time.time()-t<120: pass"])
    try:
        loaded = _run(seeds)
    finally:
        busy.kill()
        busy.wait()
    for q, b in zip(quiet, loaded):
        assert q[:4] == b[:4]
        assert len(q[3]) > 10 and all(x > 0 for x in q[3])
        assert len(q[4]) == len(q[3])  # the wall clock of every call is recorded too


def test_seed_blocks_are_named_once_and_the_final_block_is_never_chosen_on():
    assert (DEVELOPMENT.start, CALIBRATION.start, FINAL.start, FINAL.stop) == (10_000, 20_000, 30_000, 30_100)
    assert block_of(10_005) == "development" and block_of(20_000) == "calibration" and block_of(30_099) == "final"
    assert block_of(30_100) is None and block_of(5) is None
    assert FINAL.seeds(100) == list(range(30_000, 30_100))
    with pytest.raises(ValueError, match="final block"):
        FINAL.seeds(101)
    with pytest.raises(ValueError, match="final block"):
        refuse_final([29_999, 30_000], "a tau sweep")
    refuse_final(CALIBRATION.seeds(60), "a tau sweep")  # fine


def test_calibrate_refuses_the_final_block(tmp_path):
    from fardp.cli import main

    with pytest.raises(SystemExit, match="final block"):
        main(["calibrate", "--policy", str(tmp_path), "--task", TASK, "--trials", "2", "--seed-start", "30000"])


# ----- paper_tables --protocol v2 -------------------------------------------------------------------------------
def _v2(tmp_path, *extra):
    from benchmarks import paper_tables

    return paper_tables.main(["--protocol", "v2", "--preset", "tiny", "--trials", "2", "--tasks", "dual_button_press",
                              "--methods", "regression", "--out", str(tmp_path / "out"),
                              "--results", str(tmp_path / "v2.json"), *extra])


def test_a_v2_table_refuses_seeds_outside_the_final_block(tmp_path):
    with pytest.raises(SystemExit, match="final block"):
        _v2(tmp_path, "--block", "development")
    with pytest.raises(SystemExit, match="final block"):
        _v2(tmp_path, "--seed-start", "10000")


@pytest.mark.slow
def test_a_v2_row_keeps_every_trial_its_demos_hash_and_prints_verdicts(tmp_path, capsys):
    from benchmarks import paper_tables
    from fardp.eval.trial_rows import ROW_FIELDS, read_cell

    assert _v2(tmp_path) == 0
    data = json.loads((tmp_path / "v2.json").read_text())
    assert (data["protocol"], data["block"], data["latency"]) == ("v2", "final", "profile")
    row = data["results"]["regression"]["dual_button_press"]
    assert row["seeds"] == [30000, 30001] and row["demos_hash"] == data["demos"]["dual_button_press"]
    header, trials = read_cell(tmp_path / row["trials_file"])
    assert header["demos_hash"] == row["demos_hash"] and header["latency"] == "profile"
    assert header["config"]["eval"] and header["latency_profile_sha256"]
    assert [t["seed"] for t in trials] == [30000, 30001] and set(ROW_FIELDS) <= set(trials[0])
    assert all(t["latency_charged_median_ms"] > 0 for t in trials)
    capsys.readouterr()
    assert paper_tables.main(["--results", str(tmp_path / "v2.json"), "--print-only", "--verdicts",
                              "--tasks", "dual_button_press"]) == 0
    out = capsys.readouterr().out
    assert "protocol v2" in out and "Verdicts" in out and "Table I: FA-RDP > ImplicitRDP" in out
    # the same file will not take a row trained on other demos
    store = paper_tables.ResultsFile.read(tmp_path / "v2.json")
    with pytest.raises(SystemExit, match="one demo set"):
        store.check_demos("dual_button_press", "0" * 64)


def test_verdicts_read_the_committed_four_lane_file_and_mark_its_paired_tests_unavailable(capsys):
    from benchmarks import paper_tables

    assert paper_tables.main(["--results", "benchmarks/results/paper_tables_cpu-small_4lanes.json", "--print-only",
                              "--verdicts"]) == 0
    out = capsys.readouterr().out
    verdict_lines = [line for line in out.splitlines() if line.split(" ")[0] in
                     ("SUPPORTED", "CONTRADICTED", "UNDECIDED", "NO")]
    assert len(verdict_lines) == 12  # ten claims of the paper, two ablations
    assert "paired tests unavailable" in out and "McNemar: unavailable" in out
    assert "UNDECIDED    Table I: FA-RDP > ImplicitRDP" in out  # 43.3% vs 41.7% at n = 20 per cell
    assert "NO DATA      Fig. 9" in out


def test_a_task_override_is_refused_when_malformed(tmp_path):
    with pytest.raises(SystemExit, match="unknown task 'dual_nothing'"):
        _v2(tmp_path, "--task-override", "dual_nothing", "data.end_at_retract=true")
    with pytest.raises(SystemExit, match="expected KEY=VALUE"):
        _v2(tmp_path, "--task-override", "dual_button_press", "data.end_at_retract")
    assert not (tmp_path / "v2.json").exists()


@pytest.mark.slow
def test_a_task_override_trains_only_its_task_is_recorded_and_its_rows_can_be_carried_over(tmp_path, capsys):
    """A setting that belongs to one task: its rows train under it, the file records it per task and refuses a
    run without it, and another file under the same lists takes the row over (same trials, no training) while a
    file under other lists is told which key differs."""
    from benchmarks import paper_tables
    from fardp.eval.trial_rows import read_cell

    override = ["--task-override", "dual_button_press", "data.end_at_retract=true"]
    assert _v2(tmp_path, *override, "--task-override", "dual_box_flip", "data.end_at_success=true") == 0
    data = json.loads((tmp_path / "v2.json").read_text())
    assert data["task_overrides"] == {"dual_box_flip": ["data.end_at_success=true"],
                                      "dual_button_press": ["data.end_at_retract=true"]}
    row = data["results"]["regression"]["dual_button_press"]
    header, trials = read_cell(tmp_path / row["trials_file"])
    assert header["config"]["data"]["end_at_retract"] is True and header["config"]["data"]["end_at_success"] is False
    assert "data.end_at_retract=true" in header["overrides"]
    with pytest.raises(SystemExit, match="task_overrides"):  # the same file, without the task's setting
        _v2(tmp_path)

    # a second file under the same lists carries the row over from the first, without training it again
    other = tmp_path / "other.json"
    argv = ["--protocol", "v2", "--preset", "tiny", "--trials", "2", "--tasks", "dual_button_press", "--methods",
            "regression", "--out", str(tmp_path / "out2"), "--results", str(other), "--adopt-from",
            str(tmp_path / "v2.json"), *override]
    assert paper_tables.main(argv) == 0
    taken = json.loads(other.read_text())
    got = taken["results"]["regression"]["dual_button_press"]
    assert (got["k"], got["n"], got["commit"]) == (row["k"], row["n"], row["commit"])
    assert got["adopted_from"] == "v2.json" and read_cell(tmp_path / got["trials_file"])[1] == trials
    assert taken["demos"]["dual_button_press"] == data["demos"]["dual_button_press"]
    assert not (tmp_path / "out2").exists()  # no demos recorded, nothing trained

    # a file whose lists leave the button without the setting is told why, and takes nothing
    capsys.readouterr()
    store = paper_tables.ResultsFile.open(tmp_path / "plain.json", "tiny", 2, [], protocol="v2", block="final",
                                          latency="profile")
    sha = header["latency_profile_sha256"]
    assert paper_tables.adopt_rows(store, tmp_path / "v2.json", ["dual_button_press"], ["regression"],
                                   lambda task, row: [], "tiny", sha) == []
    assert "its config differs in data.end_at_retract" in capsys.readouterr().out
    assert paper_tables.adopt_rows(store, tmp_path / "v2.json", ["dual_button_press"], ["regression"],
                                   lambda task, row: ["data.end_at_retract=true"], "tiny", "0" * 64) == []
    assert "another latency profile" in capsys.readouterr().out
    with pytest.raises(SystemExit, match="its trials is 2"):
        paper_tables.adopt_rows(paper_tables.ResultsFile.open(tmp_path / "t20.json", "tiny", 20, [], protocol="v2",
                                                              block="final", latency="profile"),
                                tmp_path / "v2.json", ["dual_button_press"], ["regression"],
                                lambda task, row: [], "tiny", sha)


def test_every_row_of_the_committed_per_task_file_is_under_its_protocol():
    """retest_v4.json carries rows made at several commits (some taken over from the v2 and v3 files): each one
    passes the file's own adoption rule under today's code (its stored config is the one the file's lists give
    it, on the task's demos and the committed latency profile) and ran on the file's seeds, so a default that
    changes later cannot turn a row into another protocol unnoticed."""
    from benchmarks import paper_tables
    from fardp.eval.latency import LatencyProfile
    from fardp.eval.trial_rows import read_cell
    from fardp.experiment import load_experiment

    path = Path(__file__).resolve().parent.parent / "benchmarks" / "results" / "retest_v4.json"
    data = json.loads(path.read_text())
    assert data["task_overrides"] == {"dual_box_flip": ["data.end_at_retract=true"]}
    assert "data.end_at_retract=true" not in data["overrides"]
    store = paper_tables.ResultsFile.read(path)
    profile = load_experiment(data["preset"], data["overrides"]).eval.latency_profile or None
    profile_sha = LatencyProfile.load(profile).sha256()
    checked = 0
    for row, by_task in data["results"].items():
        for task, cell in by_task.items():
            header, trials = read_cell(path.parent / cell["trials_file"])
            overrides = paper_tables.overrides_of_row(data["overrides"], data["task_overrides"], task, row)
            assert paper_tables._adoption_refusal(store, task, header, overrides, data["preset"],
                                                  profile_sha) is None, (row, task)
            assert header["demos_hash"] == data["demos"][task] and header["seeds"] == [30000, 30099]
            assert len(trials) == cell["n"] == 100 and sum(t["success"] for t in trials) == cell["k"]
            checked += 1
    assert checked >= 13
