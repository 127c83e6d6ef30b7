"""The 100 Hz command layer: interpolation and force compensation (pure, and in the simulator)."""
import numpy as np
import pytest

from fardp.control.command_layer import CommandLayer
from fardp.sim.tasks.base import Layout

Q = np.array([1.0, 0, 0, 0])


def test_interpolates_linearly_over_the_hold_and_starts_from_the_current_command():
    cl = CommandLayer(force_comp_lambda=0.0)
    cl.reset(0.0, np.concatenate([[0, 0, 0], Q]))
    cl.set_target(0.0, np.concatenate([[0.1, 0, 0], Q]), hold=0.1)
    assert cl.command(0.05, None)[0] == pytest.approx(0.05)
    assert cl.command(0.2, None)[0] == pytest.approx(0.1)  # holds the target after the hold
    cl.set_target(0.05, np.concatenate([[0.0, 0, 0], Q]), hold=0.1)  # early target: no jump
    cl2 = CommandLayer(force_comp_lambda=0.0)
    cl2.reset(0.0, np.concatenate([[0, 0, 0], Q]))
    cl2.set_target(0.0, np.concatenate([[0.1, 0, 0], Q]), hold=0.1)
    assert cl.command(0.05, None)[0] == pytest.approx(cl2.command(0.05, None)[0])


def test_compensation_is_translation_only_and_backs_off_along_the_applied_force():
    cl = CommandLayer(force_comp_lambda=1e-4)
    pose = np.concatenate([[0.1, 0.2, 0.3], Q])
    cl.reset(0.0, pose)
    cmd = cl.command(0.0, np.array([10.0, 0.0, -20.0]))
    np.testing.assert_allclose(cmd[:3], [0.1 - 1e-3, 0.2, 0.3 + 2e-3])
    np.testing.assert_allclose(cmd[3:], Q)
    with pytest.raises(ValueError):
        cl.set_target(0.0, np.zeros(3), 0.1)


def _press_force(lam: float, depth: float = 0.010) -> float:
    """Press ``depth`` past first contact straight down into the table (a rigid surface); return F_z."""
    from sim_helpers import lowdim_env

    env = lowdim_env("dual_button_press", force_comp_lambda=lam, wrench_noise_std=0.0, wrench_bias_drift=0.0)
    obs, info = env.reset(seed=0)
    env.outcome.force_limit = float("inf")  # a physics measurement: the object's overload rule is not the point
    xy = np.asarray(info["layout"]["start"][:2])
    touch_z = 0.01  # tool tip radius: the tip touches the table top (z = 0) here
    env.step(np.concatenate([xy, [touch_z + 0.01], Q]), 0.5)
    obs, _, _, _, info = env.step(np.concatenate([xy, [touch_z - depth], Q]), 1.5)
    return float(-info["contact_force"][2])  # the tool pushes down: world -z


def test_press_into_rigid_surface_reads_F_over_one_plus_k_lambda():
    k = 1000.0  # the carriage's position-actuator stiffness (common.xml)
    f0 = _press_force(0.0)
    assert f0 == pytest.approx(k * 0.010, rel=0.03)  # without compensation: the spring law of the carriage
    for lam in (1e-4, 3e-4):
        assert _press_force(lam) == pytest.approx(f0 / (1 + k * lam), rel=0.01)
    # the sign matters: the wrong sign would make the press stiffer, not softer
    assert _press_force(1e-4) < f0
