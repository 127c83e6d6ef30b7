"""The scripted demonstrator and what makes the tasks hard: multimodal lanes and force-only parameters."""
import numpy as np
import pytest

from fardp.eval import rollout
from fardp.records import LANES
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


def test_lanes_per_layout_gives_one_layout_several_lanes():
    from fardp.sim.config import DemosConfig
    from fardp.rigs.demos import demo_jobs

    one = demo_jobs(0, 3)  # the default: a layout per demo, whose one seed also draws its physics
    assert all(lane is None and ps == s for s, lane, ps in one)
    assert len({s for s, _, _ in demo_jobs(0, 8)}) == 8
    jobs = demo_jobs(0, 10, lanes_per_layout=4)
    assert len(jobs) == 10 and len({s for s, _, _ in jobs}) == 3
    for g in range(2):  # each whole layout: four different lanes on one seed
        group = jobs[4 * g:4 * g + 4]
        assert len({s for s, _, _ in group}) == 1
        assert {lane for _, lane, _ in group} == {"right", "middle_right", "middle_left", "left"}
    assert jobs[0][0] == demo_jobs(0, 1)[0][0]  # layout i uses the seed demo i would have used
    two = demo_jobs(0, 6, lanes_per_layout=2)
    assert [len({lane for s2, lane, _ in two if s2 == s}) for s in {s for s, _, _ in two}] == [2, 2, 2]
    with pytest.raises(ValueError, match="exclude"):
        demo_jobs(0, 4, lane="left", lanes_per_layout=2)
    with pytest.raises(ValueError, match="lanes_per_layout"):
        DemosConfig(lanes_per_layout=5)


@pytest.mark.parametrize("task", ["dual_button_press", "dual_switch_toggle", "dual_box_flip"])
def test_sixty_four_lane_demos_hold_sixty_distinct_physics_draws(task):
    """Demos that share a layout must not share their hidden physics (it once gave 60 demos 15 draws)."""
    from fardp.rigs.demos import demo_jobs
    from fardp.sim.env import make_env
    from fardp.sim.config import SimConfig

    jobs = demo_jobs(0, 60, lanes_per_layout=4)
    assert len({s for s, _, _ in jobs}) == 15 and len({ps for _, _, ps in jobs}) == 60
    env = make_env(task, SimConfig(cameras=False))
    try:
        draws = set()
        for s, _, ps in jobs:
            env.reset(seed=s, options={"params_seed": ps})
            draws.add(tuple(sorted(env.params.items())))
    finally:
        env.close()
    assert len(draws) == 60


def test_a_layout_demonstrated_through_two_lanes_really_shares_its_scene(tmp_path):
    from fardp.data.episodes import EpisodeDataset
    from fardp.sim.config import SimConfig
    from fardp.rigs.demos import collect_demos

    r = collect_demos("dual_button_press", tmp_path / "d.zarr", 2, sim=SimConfig(cameras=False), progress=False,
                      lanes_per_layout=2)
    assert r["episodes"] == 2
    ds = EpisodeDataset(tmp_path / "d.zarr")
    a, b = (ds.load(n) for n in ds.names)
    assert a.attrs["seed"] == b.attrs["seed"] and a.attrs["lane"] != b.attrs["lane"]
    # ... but each demo has physics of its own, recorded with the seed that drew them
    assert a.attrs["params_seed"] != b.attrs["params_seed"] and a.attrs["params"] != b.attrs["params"]
    assert a.attrs["layout"] == b.attrs["layout"]  # the same scene at t = 0 (the button's preload may move its cap)
    np.testing.assert_allclose(a.streams["lowdim"].data[0], b.streams["lowdim"].data[0], atol=1e-3)
    for ep in (a, b):  # each demo records when it succeeded; it runs on after that (the rest of its retract)
        assert 4.0 < ep.attrs["success_t"] < ep.attrs["duration_s"]


def test_the_demos_stage_takes_lanes_per_layout_from_the_config(tmp_path):
    from fardp.data.episodes import EpisodeDataset
    from fardp.experiment import load_for_spec
    from fardp.pipeline import JobSpec, StageHooks
    from fardp.rigs.demos import run_stage

    spec = JobSpec(task="dual_button_press", preset="tiny", stages=["demos"],
                   overrides=["demos.episodes=2", "demos.workers=1", "demos.lanes_per_layout=2"])
    run_stage(spec, tmp_path, StageHooks(), load_for_spec(spec))
    ds = EpisodeDataset(tmp_path / "demos" / "demos.zarr")
    assert len({ds.load(n).attrs["seed"] for n in ds.names}) == 1


def test_bad_lane_options_leave_no_dataset_behind(tmp_path):
    from fardp.rigs.demos import collect_demos

    with pytest.raises(ValueError, match="exclude"):
        collect_demos("dual_button_press", tmp_path / "d.zarr", 2, lane="left", lanes_per_layout=2, progress=False)
    assert not (tmp_path / "d.zarr").exists()


def _collect_in_daemon(out, queue):
    from fardp.rigs.demos import collect_demos
    from fardp.sim.config import SimConfig

    try:
        r = collect_demos("dual_button_press", out, 1, workers=2, sim=SimConfig(cameras=False), progress=False)
        queue.put(("ok", r["episodes"], r["workers"]))
    except BaseException as e:  # noqa: BLE001 - reported to the test, which fails with it
        queue.put(("error", repr(e), None))


def test_demos_collect_inside_a_daemonic_worker_process(tmp_path):
    """A Celery prefork worker runs each job in a daemonic child, which may not start processes of its own: the
    demos stage of a real preset (demos.workers=2) failed there with 'daemonic processes are not allowed to have
    children'. It collects in-process instead, the same dataset."""
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    queue = ctx.Queue()
    proc = ctx.Process(target=_collect_in_daemon, args=(tmp_path / "d.zarr", queue), daemon=True)
    proc.start()
    status, episodes, workers = queue.get(timeout=120)
    proc.join(30)
    assert status == "ok", episodes
    assert (episodes, workers) == (1, 1)


def test_the_demos_pool_is_no_larger_than_the_cores_given(monkeypatch):
    from fardp.rigs import demos

    monkeypatch.setattr("fardp.threads.usable_cores", lambda: 1)
    assert demos.pool_size(2) == 1
    monkeypatch.setattr("fardp.threads.usable_cores", lambda: 4)
    assert demos.pool_size(2) == 2
