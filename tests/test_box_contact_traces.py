"""benchmarks/studies/box_contact_traces.py: box trials sorted by what their contact phase did, from constructed traces
whose story is known (a push that stops short and retracts, a box that sinks under the tool, a hold)."""
import numpy as np
import pytest

from benchmarks.studies import box_contact_traces as bct
from fardp.records import Trace, TrialRecord
from fardp.sim.tasks.dual_box_flip import UP_ANGLE

T = np.arange(0, 6, 1 / 30)


def _trial(q, contact, target_x, outcome="failure", category="lost_contact", seed=1):
    tcp_x = np.minimum(target_x, target_x - 0.003 * contact)  # 3 mm of impedance lag while touching
    ch = {"object_q": q, "contact": contact, "contact_force": 3.0 * contact, "target_x": target_x, "tcp_x": tcp_x,
          "event": np.zeros_like(T)}
    return TrialRecord(task="dual_box_flip", method="fardp-l", outcome=outcome, seed=seed,
                       failure_category=None if outcome == "success" else category,
                       info={"params": {"box_mass": 0.4}}, traces={k: Trace(T, v) for k, v in ch.items()})


def test_a_push_that_stops_short_and_retracts_is_never_up_with_its_back_off():
    touching = (T > 1) & (T < 3)
    q = np.interp(T, [1, 2.5, 3, 4], [0, 0.15, 0.1, 0])
    target = np.interp(T, [0, 2.5, 3.5, 4.5], [0, 0.008, -0.02, -0.022])  # peak at 2.5 s, then 30 mm back
    r = bct.contact_phase(_trial(q, touching.astype(float), target))
    assert r["class"] == "never_up"
    assert r["q_at_push_peak"] == pytest.approx(0.15, abs=0.01)
    assert r["backed_off_mm"] == pytest.approx(30.0, abs=0.5)
    assert r["lag_in_contact_median_mm"] == pytest.approx(3.0, abs=0.01)


def test_a_box_that_sinks_under_the_tool_and_a_held_one_are_told_apart(tmp_path):
    touching = ((T > 1) & (T < 5)).astype(float)
    target = np.interp(T, [0, 3], [0, 0.012])
    up_briefly = np.where((T > 2) & (T < 2.2), UP_ANGLE, 0.1)  # 0.2 s against the backstop, tool still on it
    up_long = np.where(T > 2, UP_ANGLE, 0.1)  # held from 2 s on
    _trial(up_briefly, touching, target, seed=1).save(tmp_path, "a")
    _trial(up_long, touching, target, outcome="success", seed=2).save(tmp_path, "b")
    _trial(np.zeros_like(T), np.zeros_like(T), target, category="timeout", seed=3).save(tmp_path, "c")
    s = bct.summarize_folder(tmp_path)
    assert s["trials"] == 3 and s["touched"] == 2 and s["successes"] == 1
    assert {r["seed"]: r["class"] for r in s["rows"]} == {1: "sank_pressing", 2: "held"}
    assert s["classes_by_failure"] == {"lost_contact": {"sank_pressing": 1}}


def test_the_demos_facts_read_touch_push_peak_angle_and_lead(tmp_path):
    from fardp.data.episodes import EpisodeDatasetWriter

    t30, t10 = np.arange(0, 3, 1 / 30), np.arange(0, 3, 0.1)
    target = np.zeros((len(t30), 7), np.float32)
    target[:, 3] = 1.0
    target[:, 0] = np.interp(t30, [0, 2, 3], [0, 0.02, -0.01])  # furthest push at 2 s
    tcp = target.copy()
    tcp[:, 0] -= 0.005 * (t30 >= 1)  # 5 mm behind the target once touching
    wrench = np.zeros((len(t30), 6), np.float32)
    wrench[t30 >= 1, 0] = 4.0
    low = np.zeros((len(t10), 13), np.float32)
    low[:, 3] = np.interp(t10, [1, 2], [0, 0.26])  # the box's hinge angle
    w = EpisodeDatasetWriter(tmp_path / "d.zarr", task="dual_box_flip")
    w.write_episode({"wrench": (t30, wrench, 30.0), "tcp_target": (t30, target, 30.0), "tcp_pose": (t30, tcp, 30.0),
                     "lowdim": (t10, low, 10.0)}, {"success_t": 2.5})
    f = bct.demo_facts(tmp_path / "d.zarr")
    assert f["first_touch_median_s"] == pytest.approx(1.0, abs=0.04)
    assert f["q_at_push_peak_median"] == pytest.approx(0.26, abs=0.01)
    assert f["lag_in_contact_median_mm"] == pytest.approx(5.0, abs=0.01) and f["success_t_max_s"] == 2.5
