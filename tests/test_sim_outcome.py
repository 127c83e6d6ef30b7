"""Lane classification from the executed path, and the automatic failure categories."""
import numpy as np
import pytest

from fardp.eval import rollout
from fardp.records import LANES
from fardp.interfaces import PolicyStep
from fardp.sim.lanes import classify_lane
from fardp.sim.outcome import OutcomeTracker
from fardp.sim.replay import OpenLoopReplay
from sim_helpers import lowdim_env, record_demo

OBST = {"front_block_right": np.array([-0.1, -0.075, 0.06]), "center_post": np.array([-0.1, 0.0, 0.06]),
        "front_block_left": np.array([-0.1, 0.075, 0.06])}


def _path(y_at_row):
    x = np.linspace(-0.3, 0.05, 50)
    return np.stack([x, np.where(x < -0.1, y_at_row * (x + 0.3) / 0.2, y_at_row)], axis=1)


@pytest.mark.parametrize("y, lane", [(-0.13, "right"), (-0.035, "middle_right"), (0.035, "middle_left"), (0.13, "left")])
def test_lane_classifier_on_constructed_paths(y, lane):
    assert classify_lane(_path(y), OBST) == lane


def test_lane_classifier_needs_a_crossing():
    assert classify_lane(np.array([[-0.3, 0.0], [-0.2, 0.05]]), OBST) is None


def test_scripted_lanes_are_classified_from_the_executed_trajectory():
    for lane in LANES:
        trial, _, _ = record_demo("dual_switch_toggle", 5, lane)
        assert trial.lane == lane
        # the classifier reads the TCP trace: the same answer from the recorded x/y channels
        xy = np.stack([trial.traces["tcp_x"].values, trial.traces["tcp_y"].values], axis=1)
        obstacles = {k: np.asarray(trial.info["layout"][k]) for k in OBST}
        assert classify_lane(xy, obstacles) == lane


def _tracker():
    return OutcomeTracker(force_limit=10.0)


def _tick(tr, t, **kw):
    facts = dict(touching_correct=False, touching_wrong=False, event=False, final_ok=False, knocked=False, contact_force=0.0)
    facts.update(kw)
    tr.update(t, **facts)


def test_failure_categories_on_constructed_cases():
    # knocked block: at once
    tr = _tracker(); _tick(tr, 0.01, knocked=True)
    assert (tr.status, tr.failure_category) == ("failure", "knocked_front_block")
    # pressing harder than the rated force (sustained, not a single spike)
    tr = _tracker()
    _tick(tr, 0.01, contact_force=50.0)  # one 10 ms spike passes the low-pass only partly
    for i in range(2, 20):
        _tick(tr, i * 0.01, touching_correct=True, contact_force=12.0)
    assert (tr.failure_category, tr.failure_detail) == ("other", "excess_force")
    # touched the right place, left before the event: lost contact
    tr = _tracker()
    for i in range(1, 30):
        _tick(tr, i * 0.01, touching_correct=True, contact_force=3.0)
    for i in range(30, 200):
        _tick(tr, i * 0.01)
    assert tr.failure_category == "lost_contact"
    # only ever pressed the wrong part: wrong contact location at the time limit
    tr = _tracker()
    for i in range(1, 100):
        _tick(tr, i * 0.01, touching_wrong=True, contact_force=3.0)
    tr.finish(touching_correct=False, final_ok=False)
    assert tr.failure_category == "wrong_contact_location"
    # never got there: timeout
    tr = _tracker()
    _tick(tr, 0.01)
    tr.finish(touching_correct=False, final_ok=False)
    assert tr.failure_category == "timeout"
    # the event, then letting go: success
    tr = _tracker()
    for i in range(1, 30):
        _tick(tr, i * 0.01, touching_correct=True, event=i > 20, final_ok=True, contact_force=3.0)
    for i in range(30, 60):
        _tick(tr, i * 0.01, final_ok=True)
    assert tr.status == "success"
    assert tr.decided_t == pytest.approx(0.29 + tr.rules.release_s)  # last contact at 0.29 s, then the release


def test_a_still_running_tracker_has_no_decision_time():
    tr = _tracker()
    _tick(tr, 0.01, touching_correct=True, contact_force=1.0)
    assert tr.status == "running" and tr.decided_t is None


def test_categories_fire_in_simulation():
    env = lowdim_env("dual_button_press", episode_seconds=4.0)
    # straight at the button: through the centre post
    obs, info = env.reset(seed=2)
    c = np.asarray(info["layout"]["contact"])
    trial = rollout(OpenLoopReplay(np.concatenate([c, [1, 0, 0, 0]])[None], hold=3.0), env, latency=0.0, seed=2)
    assert trial.failure_category == "knocked_front_block"
    # standing still: timeout
    obs, info = env.reset(seed=2)
    still = OpenLoopReplay(obs["tcp_pose"][None], hold=0.5)
    assert rollout(still, env, latency=0.0, seed=2).failure_category == "timeout"
    # pressing the panel beside the button: wrong contact location
    trial, targets, hold = record_demo("dual_button_press", 2, "left")
    beside = targets.copy()
    beside[:, 1] += np.where(targets[:, 0] > c[0] - 0.05, 0.035, 0.0)  # shift the last part of the path sideways
    trial = rollout(OpenLoopReplay(beside, hold), lowdim_env("dual_button_press", episode_seconds=9.0), latency=0.0, seed=2)
    assert trial.failure_category == "wrong_contact_location", (trial.failure_category, trial.info["failure_detail"])
