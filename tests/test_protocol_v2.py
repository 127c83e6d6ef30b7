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


# ----- the committed files under protocol v2 (the re-test is the campaign campaigns/retest_v4.yaml) -----------
REPO = Path(__file__).resolve().parent.parent
RETEST_SPEC = REPO / "campaigns" / "retest_v4.yaml"
RESULTS = REPO / "benchmarks" / "results"


def test_verdicts_read_the_committed_four_lane_file_and_mark_its_paired_tests_unavailable():
    """A protocol v1 file keeps k/n only: its verdicts are read all the same, with the paired tests unavailable."""
    from fardp.eval.results_file import ResultsFile
    from fardp.eval.tables import TASKS

    out = ResultsFile.read(RESULTS / "paper_tables_cpu-small_4lanes.json").verdicts(TASKS)
    verdict_lines = [line for line in out.splitlines() if line.split(" ")[0] in
                     ("SUPPORTED", "CONTRADICTED", "UNDECIDED", "NO")]
    assert len(verdict_lines) == 12  # ten claims of the paper, two ablations
    assert "paired tests unavailable" in out and "McNemar: unavailable" in out
    assert "UNDECIDED    Table I: FA-RDP > ImplicitRDP" in out  # 43.3% vs 41.7% at n = 20 per cell
    assert "NO DATA      Fig. 9" in out


def test_a_task_override_belongs_to_its_task_only():
    """The box's data setting (data.end_at_retract) trains every row of the box under it, and no other task's."""
    from fardp.campaign.spec import load_spec

    spec = load_spec(RETEST_SPEC)
    assert spec.task_overrides == {"dual_box_flip": ["data.end_at_retract=true"]}
    for row in ("fardp", "regression", "fardp_eq3"):
        assert spec.config(row, "dual_box_flip").data.end_at_retract is True
        assert spec.config(row, "dual_button_press").data.end_at_retract is False
        assert spec.config(row, "dual_switch_toggle").data.end_at_retract is False


def test_every_row_of_the_committed_per_task_file_is_under_its_protocol():
    """retest_v4.json carries rows made at several commits (some made for the v2 and v3 files): each one ran
    under the campaign spec's protocol as today's code reads it (its stored config is the one the spec gives the
    row on the task: tests/test_campaign_spec.py), on the task's demos, under the committed latency profile and on
    the spec's final seeds, so a default that changes later cannot turn a row into another protocol unnoticed."""
    from fardp.campaign.spec import load_spec
    from fardp.eval.latency import LatencyProfile
    from fardp.eval.trial_rows import read_cell

    spec = load_spec(RETEST_SPEC)
    data = json.loads((RESULTS / "retest_v4.json").read_text())
    profile_sha = LatencyProfile.load(spec.latency_profile or None).sha256()
    checked = 0
    for row, by_task in data["results"].items():
        for task, cell in by_task.items():
            header, trials = read_cell(RESULTS / cell["trials_file"])
            assert header["latency_profile_sha256"] == profile_sha and header["latency"] == spec.latency, (row, task)
            assert header["demos_hash"] == data["demos"][task] == spec.demos[task].sha256, (row, task)
            assert [t["seed"] for t in trials] == spec.block_seeds("final"), (row, task)
            assert len(trials) == cell["n"] == 100 and sum(t["success"] for t in trials) == cell["k"]
            checked += 1
    assert checked == len(spec.rows) * len(spec.tasks)
