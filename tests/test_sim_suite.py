"""One parametrised suite over every task: API shape, determinism, randomised reset, healthy physics."""
import numpy as np
import pytest

from fardp.interfaces import CAMERA_HISTORY, HISTORY, PolicyStep
from fardp.sim.config import SimConfig
from fardp.sim.env import make_env
from fardp.sim.tasks import get_task
from fardp.vocabulary.tasks import TASK_NAMES
from sim_helpers import TASKS, lowdim_env

assert set(TASKS) == set(TASK_NAMES)


def _random_run(env, seed: int, steps: int = 60) -> np.ndarray:
    """Random targets around the start pose (some drive into obstacles and objects)."""
    rng = np.random.default_rng(seed)
    obs, info = env.reset(seed=seed)
    tcp = []
    for _ in range(steps):
        target = obs["tcp_pose"].copy()
        target[:3] = np.asarray(info["layout"]["start"]) + rng.uniform([-0.05, -0.2, -0.04], [0.4, 0.2, 0.1])
        obs, _, terminated, truncated, info = env.step(PolicyStep(target, hold=0.1))
        tcp.append(obs["tcp_pose"][:3])
        if terminated or truncated:
            break
    return np.asarray(tcp)


@pytest.mark.parametrize("task", TASKS)
def test_deterministic_for_a_seed_and_no_mujoco_warnings_under_random_controls(task):
    env = lowdim_env(task)
    a = _random_run(env, seed=3)
    assert env.warnings() == {}
    b = _random_run(env, seed=3)
    np.testing.assert_array_equal(a, b)
    for seed in range(4):
        _random_run(env, seed=100 + seed)
        assert env.warnings() == {}, f"seed {100 + seed}: {env.warnings()}"


@pytest.mark.parametrize("task", TASKS)
def test_reset_randomises_layout_and_hidden_parameters(task):
    env = lowdim_env(task)
    _, i0 = env.reset(seed=0)
    _, i1 = env.reset(seed=1)
    assert i0["layout"]["object_pos"] != i1["layout"]["object_pos"]
    assert i0["layout"]["front_block_left"] != i1["layout"]["front_block_left"]
    assert i0["params"] != i1["params"]
    _, again = env.reset(seed=0)
    assert again["params"] == i0["params"] and again["layout"] == i0["layout"]
    # parts can be drawn from other seeds: same layout, other hidden parameters
    _, mixed = env.reset(seed=0, options={"params_seed": 1})
    assert mixed["layout"] == i0["layout"] and mixed["params"] == i1["params"]
    lo_hi = get_task(task).param_ranges
    for seed in range(10):
        _, info = env.reset(seed=seed)
        for k, (lo, hi) in lo_hi.items():
            assert lo <= info["params"][k] <= hi


@pytest.mark.parametrize("task", TASKS)
def test_observation_and_info_keys(task):
    env = lowdim_env(task)
    obs, info = env.reset(seed=0)
    assert obs["tcp_pose"].shape == (7,) and obs["tcp_pose_hist"].shape == (HISTORY, 7)
    assert obs["wrench"].shape == (HISTORY, 6) and obs["wrench_t"].shape == (HISTORY,)
    assert obs["lowdim"].shape == (CAMERA_HISTORY, 13) and obs["image_t"].shape == (CAMERA_HISTORY,)
    assert "rgb_wrist" not in obs
    for key in ("success", "contact", "contact_force", "lane", "failure_category", "params", "layout", "event"):
        assert key in info
    obs, *_ = env.step(None, 1.0)
    t = obs["wrench_t"]
    assert np.all(np.diff(t[-30:]) > 0) and t[-1] == pytest.approx(1.0, abs=0.011)  # (older slots: padding)
    np.testing.assert_allclose(np.diff(t[-20:]).mean(), 1 / 30, rtol=0.05)  # a 30 Hz stream
    # noise, bias and latency: a tool at rest in free space still reads a little
    assert 0 < np.abs(obs["wrench"][-30:, :3]).mean() < 1.0


def test_cameras_render_both_views_at_10_hz():
    env = make_env("dual_button_press", SimConfig(cameras=True, image_size=32))
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(None, 0.5)
    assert obs["rgb_wrist"].shape == (CAMERA_HISTORY, 32, 32, 3) and obs["rgb_wrist"].dtype == np.uint8
    assert obs["rgb_third"].shape == (CAMERA_HISTORY, 32, 32, 3)
    np.testing.assert_allclose(np.diff(obs["image_t"]), 0.1, atol=1e-6)
    assert not np.array_equal(obs["rgb_wrist"][-1], obs["rgb_third"][-1])
    assert obs["rgb_third"][-1].std() > 5  # not a blank frame
    env.close()


def test_unknown_names_are_clear_errors():
    with pytest.raises(KeyError, match="known tasks: dual_box_flip"):
        get_task("dual_cup_stack")
    env = lowdim_env("button")  # aliases work
    with pytest.raises(KeyError, match="known: params"):
        env.reset(seed=0, options={"difficulty": "hard"})
    with pytest.raises(KeyError, match="button_stiffness"):
        env.reset(seed=0, options={"params": {"stiffness": 1.0}})
