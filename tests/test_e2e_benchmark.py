"""benchmarks/e2e_button.py end to end on the tiny preset: one JSON line with the stage wall times, success,
lanes, the Fig. 9 sigma contrast and each sampler alone (so the benchmark that reports issue 4 cannot rot)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from benchmarks import e2e_button
from test_baselines import OVERRIDES


def _run(tmp_path, capsys, *extra) -> dict:
    e2e_button.main(["--out", str(tmp_path / "run"), "--preset", "tiny", "--trials", "2", "--contrasts", "1", *extra,
                     *[o for o in OVERRIDES if not o.startswith("sim.episode_seconds")]])  # demos need full episodes
    line = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith('{"benchmark": "e2e"')]
    assert len(line) == 1
    return json.loads(line[0])


@pytest.mark.slow
def test_the_e2e_benchmark_reports_every_number(tmp_path, capsys):
    res = _run(tmp_path, capsys)
    assert set(res["stage_wall_s"]) == {"demos", "stage1", "stage2", "stage3", "eval"}
    assert res["success_all"]["n"] == 2 and res["success_first20"]["n"] == 2
    assert {m: r["n"] for m, r in res["contrasts"].items()} == {"l": 1, "h": 1}
    assert (tmp_path / "run" / "eval-l").is_dir() and (tmp_path / "run" / "eval-h").is_dir()
    assert sum(g["n"] for g in res["press"].values()) == 2  # the press facts of every trial, by outcome
    assert sum(g["n"] for g in res["modes_before_contact"]["by_first_mode"].values()) == 2
    # a rerun resumes: nothing is redone, and the stage wall times are the first run's, not the skip's
    again = _run(tmp_path, capsys)
    assert again["stage_wall_s"] == res["stage_wall_s"] and again["success_all"] == res["success_all"]

    assert res["tau"] == 3.5 and res["calibration"] is None  # stage 2's tau until a calibration says otherwise

    # --calibrate sweeps tau on held-out seeds after stage 3, sets the tau-3.5 evaluation aside and redoes it
    cal = _run(tmp_path, capsys, "--calibrate", "2,1000", "--calibrate-trials", "1")
    run = tmp_path / "run"
    stored = json.loads((run / "calibration.json").read_text())
    assert stored["seeds"] == [20_000] and [r["tau"] for r in stored["sweep"]] == [2.0, 1000.0]
    assert cal["tau"] == stored["tau"] == cal["calibration"]["tau"] and cal["tau"] in (2.0, 1000.0)
    assert (run / "eval-tau3.5" / "trials").is_dir() and "calibrate" in cal["stage_wall_s"]
    assert cal["stage_wall_s"]["eval"] != res["stage_wall_s"]["eval"]  # evaluated again, with the new tau
    from fardp.records import load_trials
    assert {t.info["tau"] for t in load_trials(run / "eval" / "trials")} == {cal["tau"]}  # not stage 2's 3.5
    assert all("tau" not in t.info for t in load_trials(run / "eval-h"))  # one mode: no threshold was used
    # the same sweep again is reused, and the evaluation that matches it is kept
    again = _run(tmp_path, capsys, "--calibrate", "2,1000", "--calibrate-trials", "1")
    assert again["stage_wall_s"] == cal["stage_wall_s"] and again["success_all"] == cal["success_all"]


def _trial(outcome, modes, contact_at, failure=None):
    from fardp.records import MODES, Trace, TrialRecord

    t = np.arange(len(modes)) / 30.0
    contact = (t >= contact_at).astype(float)
    return TrialRecord(task="dual_button_press", method="fardp", outcome=outcome, failure_category=failure,
                       traces={"mode": Trace(t, [MODES[m] for m in modes]), "contact": Trace(t, contact),
                               "sigma": Trace(t, np.ones(len(t)))})


def test_modes_before_contact_groups_outcomes_by_the_sampler_that_chose_the_lane():
    recs = [_trial("success", "llllhhhh", contact_at=4 / 30),  # the approach in l, contact handled in h
            _trial("failure", "hhhhhhhh", contact_at=2 / 30, failure="knocked_front_block"),
            _trial("failure", "hhllllll", contact_at=99.0, failure="timeout")]  # never touched: all calls count
    res = e2e_button.modes_before_contact(recs)
    assert res["by_first_mode"] == {"h": {"n": 2, "k": 0, "failures": {"knocked_front_block": 1, "timeout": 1}},
                                    "l": {"n": 1, "k": 1, "failures": {}}}
    assert res["pre_contact_l_share_mean"] == pytest.approx((1.0 + 0.0 + 0.75) / 3)
    assert e2e_button.sigma_by_contact(recs)["n_calls_pre"] == 4 + 2 + 8


def test_calibrate_rejects_taus_that_are_not_thresholds():
    for bad in ("x", "", "0.5,3"):
        with pytest.raises(SystemExit):
            e2e_button.parse_taus(bad)
    assert e2e_button.parse_taus("3.5, 8") == [3.5, 8.0]
