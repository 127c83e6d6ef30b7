"""The per-trial press facts (fardp/eval/press.py, benchmarks/studies/press_facts.py) read off saved traces: a 10 Hz
scripted press that overloads keeps pushing after the click, a 30 Hz one that succeeds stops."""
from __future__ import annotations

import json

import pytest

from benchmarks.studies import press_facts as bench
from fardp.eval.press import press_facts, summarize_press
from fardp.records import load_trials
from fardp.sim.rollout import rollout
from fardp.interfaces import PolicyStep
from fardp.sim.config import SimConfig
from fardp.sim.demonstrator import ScriptedDemonstrator
from fardp.sim.env import make_env

SEED = 10000  # a 10 Hz press overshoots here, a 30 Hz one succeeds (tests/test_press_reactivity.py)


class ModeReporting:
    """The demonstrator, reporting a frequency mode per call as a policy does."""

    def __init__(self, demo, mode, calls_per_chunk):
        self.demo, self.mode, self.calls_per_chunk = demo, mode, calls_per_chunk

    def reset(self, seed=None):
        self.demo.reset(seed)
        self.calls = 0

    def act(self, obs) -> PolicyStep:
        step = self.demo.act(obs)
        tick = float(self.calls % self.calls_per_chunk == 0)  # a new chunk every second, as FA-RDP's slow loop
        self.calls += 1
        return PolicyStep(step.target, hold=step.hold,
                          info={**(step.info or {}), "mode": self.mode, "slow_tick": tick})


@pytest.fixture(scope="module")
def trials(tmp_path_factory):
    env = make_env("dual_button_press", SimConfig(cameras=False))
    folder = tmp_path_factory.mktemp("trials")
    out = {}
    for hz, mode in ((30, "h"), (10, "l")):
        r = rollout(ModeReporting(ScriptedDemonstrator(env, seed=SEED, hz=hz), mode, calls_per_chunk=hz), env, latency=0.026,
                    seed=SEED, method=f"scripted-{hz}hz")
        r.save(folder, f"trial_{hz}hz")
        out[hz] = r
    return folder, out


def test_the_trace_says_when_the_object_gave_way_and_how_loaded_it_was(trials):
    _, by_hz = trials
    tr = by_hz[30].traces
    assert {"object_q", "event", "load", "load_limit"} <= set(tr)
    assert tr["event"].values[0] == 0 and tr["event"].values[-1] == 1
    assert tr["object_q"].values.max() > tr["object_q"].values[0]
    assert (tr["load_limit"].values > 0).all()


def test_an_overload_pushed_on_after_the_click_and_a_success_did_not(trials):
    _, by_hz = trials
    fast, slow = press_facts(by_hz[30]), press_facts(by_hz[10])
    assert fast.outcome == "success" and slow.failure == "excess_force"
    assert fast.event_t is not None and slow.event_t is not None
    assert fast.mode_at_contact == "h" and slow.mode_at_event == "l"
    assert slow.push_after_event_mm > 2 * fast.push_after_event_mm
    assert slow.peak_ratio >= 1.0 > fast.peak_ratio  # the physics-rate peak, not only the 30 Hz samples
    assert slow.peak_after_event_s > 0
    # the overload's target went on before its load peaked; the next chunk after the click came within a second
    assert 0 <= slow.push_onset_after_event_s < slow.peak_after_event_s
    for f in (fast, slow):
        assert 0 < f.tick_after_event_s <= 1.0 + 1e-6
    assert fast.short_mm is None and fast.contact_t < fast.event_t


def test_a_trial_that_never_touches_reports_how_far_short_it_stopped(trials):
    env = make_env("dual_button_press", SimConfig(cameras=False, episode_seconds=2.0))
    r = rollout(ScriptedDemonstrator(env, seed=SEED), env, latency=0.0, seed=SEED, method="scripted")
    f = press_facts(r)
    assert f.contact_t is None and f.event_t is None and f.push_after_event_mm is None
    assert f.push_onset_after_event_s is None and f.tick_after_event_s is None
    assert f.short_mm > 30  # two seconds in, the approach is still far from the button


def test_old_records_without_the_object_channels_give_none(trials):
    _, by_hz = trials
    r = by_hz[10]
    old = type(r)(**{**r.__dict__, "traces": {k: v for k, v in r.traces.items()
                                              if k not in ("event", "load", "load_limit", "object_q")}})
    f = press_facts(old)
    assert f.event_t is None and f.peak_ratio is None and f.contact_t is not None


def test_the_benchmark_reads_a_folder_and_groups_by_outcome(trials, capsys):
    folder, by_hz = trials
    assert len(load_trials(folder)) == 2
    bench.main([str(folder)])
    out = capsys.readouterr().out
    assert "excess_force" in out and "push mm" in out
    summary = json.loads(out.strip().splitlines()[-1])["folders"][str(folder)]
    assert summary == summarize_press([press_facts(by_hz[30]), press_facts(by_hz[10])])
    assert summary["excess_force"]["n"] == 1 and summary["success"]["mode_at_contact"] == {"h": 1}


def test_the_benchmark_refuses_a_missing_folder(tmp_path):
    with pytest.raises(SystemExit, match="not a folder"):
        bench.main([str(tmp_path / "nope")])
    with pytest.raises(SystemExit, match="no saved trials"):
        bench.main([str(tmp_path)])
