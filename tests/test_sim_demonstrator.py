"""The scripted demonstrator and what makes the tasks hard: multimodal lanes and force-only parameters."""
import numpy as np
import pytest

from fardp.eval import rollout
from fardp.eval.records import LANES
from fardp.sim.demonstrator import ScriptedDemonstrator
from fardp.sim.replay import OpenLoopReplay, mean_trajectory
from sim_helpers import TASKS, lowdim_env, record_demo

SEEDS = range(20)


@pytest.mark.parametrize("task", TASKS)
def test_demonstrator_succeeds_on_20_seeds_covering_every_lane(task):
    """20 seeds, the lane cycling through all four (5 episodes each; a full 20-per-lane sweep of every
    task measured 80/80 when this was written, see the README)."""
    env = lowdim_env(task)
    results = [rollout(ScriptedDemonstrator(env, lane=LANES[s % 4], seed=s), env, latency=0.0, seed=s) for s in SEEDS]
    wins = sum(r.outcome == "success" for r in results)
    assert wins >= 19, f"{task}: {wins}/20 ({[(r.seed, r.failure_category) for r in results if r.outcome != 'success']})"
    # every lane is covered, and the lane label read off the executed path is the lane the script took
    assert [r.lane for r in results] == [LANES[s % 4] for s in SEEDS]


def test_lane_can_be_forced_through_reset_options():
    env = lowdim_env("dual_switch_toggle")
    trial = rollout(ScriptedDemonstrator(env, seed=0), env, latency=0.0, seed=1, options={"lane": "middle_right"})
    assert trial.outcome == "success" and trial.lane == "middle_right"


def test_unforced_lanes_are_drawn_uniformly():
    env = lowdim_env("dual_button_press")
    demo = ScriptedDemonstrator(env, seed=0)
    counts = {lane: 0 for lane in LANES}
    for s in range(400):
        env.reset(seed=s)
        demo.reset()
        counts[demo.lane] += 1
    assert all(70 <= c <= 130 for c in counts.values()), counts


@pytest.mark.parametrize("task", TASKS)
def test_mean_of_the_four_lanes_is_not_a_valid_path(task):
    """Averaging the modes per timestep (what a regression policy does) must fail."""
    for seed in (0, 1):
        demos = [record_demo(task, seed, lane) for lane in LANES]
        assert all(trial.outcome == "success" for trial, _, _ in demos)
        mean = mean_trajectory([targets for _, targets, _ in demos])
        env = lowdim_env(task)
        trial = rollout(OpenLoopReplay(mean, demos[0][2]), env, latency=0.0, seed=seed)
        assert trial.outcome == "failure"
        assert trial.failure_category in ("knocked_front_block", "wrong_contact_location", "timeout")


@pytest.mark.parametrize("task", TASKS)
def test_open_loop_replay_fails_under_other_hidden_parameters_but_reactive_demos_succeed(task):
    """Same layout, other hidden parameters: the blind replay of one demo succeeds at most half the time,
    the force-reactive demonstrator on the same 20 episodes at least 19 times."""
    demo_seed = 0
    trial, targets, hold = record_demo(task, demo_seed, "right")
    assert trial.outcome == "success"
    env = lowdim_env(task)
    replay = OpenLoopReplay(targets, hold)
    options = [{"params_seed": 1000 + i} for i in range(20)]
    blind = [rollout(replay, env, latency=0.0, seed=demo_seed, options=o) for o in options]
    reactive = [rollout(ScriptedDemonstrator(env, lane="right", seed=0), env, latency=0.0, seed=demo_seed, options=o)
                for o in options]
    blind_wins = sum(r.outcome == "success" for r in blind)
    reactive_wins = sum(r.outcome == "success" for r in reactive)
    assert reactive_wins >= 19, reactive_wins
    assert blind_wins <= 10, f"open-loop replay succeeded {blind_wins}/20"
    # and it fails the way an unreactive press fails: too little, or too much
    assert {r.failure_category for r in blind if r.outcome != "success"} <= {"lost_contact", "timeout", "other"}
