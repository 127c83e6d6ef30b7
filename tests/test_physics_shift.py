"""The physics shift (fardp.sim.physics_shift, eval.physics_shift, `fardp eval --physics-shift`): hidden parameters
drawn beyond their training range, above its top; shift 0 draws exactly what every committed cell ran on; the
shift a trial ran under is in its info, config and trial row; a bad shift is refused before anything runs."""
import numpy as np
import pytest

from fardp.cli import main as cli_main
from fardp.config import ConfigError
from fardp.eval.config import EvalConfig
from fardp.eval.evaluate import evaluate
from fardp.eval.trial_rows import trial_row
from fardp.experiment import load_experiment
from fardp.interfaces import PolicyStep
from fardp.sim.config import SimConfig
from fardp.sim.physics_shift import MAX_PHYSICS_SHIFT
from fardp.sim.tasks import get_task
from tests.sim_helpers import TASKS, lowdim_env

# env.reset(seed)["params"] as the simulator drew them before the physics shift existed (main at 5335fd7): the
# draws of the committed cells' seeds, which must not move
BEFORE = {
    ("dual_box_flip", 0): {"box_mass": 0.5558955165112537, "box_com_offset": 0.0011427610041245262,
                           "box_friction": 0.1300908086891972},
    ("dual_box_flip", 30000): {"box_mass": 0.36468259619457694, "box_com_offset": -0.00944742312313889,
                               "box_friction": 0.08643555885093443},
    ("dual_box_flip", 40099): {"box_mass": 0.4860690350222941, "box_com_offset": 0.00879161745214973,
                               "box_friction": 0.061860318921040706},
    ("dual_switch_toggle", 0): {"switch_force": 9.062779725864141},
    ("dual_switch_toggle", 30000): {"switch_force": 4.9995051691347605},
    ("dual_switch_toggle", 40099): {"switch_force": 7.57896699422375},
    ("dual_button_press", 0): {"button_stiffness": 1111.7910330225075, "button_threshold": 0.005228552200824905},
    ("dual_button_press", 30000): {"button_stiffness": 729.3651923891539, "button_threshold": 0.0031105153753722223},
    ("dual_button_press", 40099): {"button_stiffness": 972.1380700445883, "button_threshold": 0.006758323490429947},
}


@pytest.mark.parametrize("task,seed", sorted(BEFORE))
def test_shift_zero_draws_exactly_what_the_simulator_drew_before(task, seed):
    env = lowdim_env(task)
    assert env.reset(seed=seed)[1]["params"] == BEFORE[task, seed]  # bit for bit, the default path
    _, info = env.reset(seed=seed, options={"physics_shift": 0.0})
    assert info["params"] == BEFORE[task, seed] and info["physics_shift"] == 0.0


@pytest.mark.parametrize("task", TASKS)
@pytest.mark.parametrize("shift", [0.3, MAX_PHYSICS_SHIFT])
def test_a_shift_draws_every_hidden_parameter_above_its_training_range(task, shift):
    env = lowdim_env(task)
    ranges = get_task(task).param_ranges
    drawn = {k: [] for k in ranges}
    for seed in range(40000, 40040):
        _, info = env.reset(seed=seed, options={"physics_shift": shift})
        assert info["physics_shift"] == shift
        _, inside = env.reset(seed=seed)
        for k, (lo, hi) in ranges.items():
            v = info["params"][k]
            assert hi <= v <= hi + shift * (hi - lo), (k, v)
            # the same random number as the seed's in-range draw: only the interval moved
            assert (v - hi) / (shift * (hi - lo)) == pytest.approx((inside["params"][k] - lo) / (hi - lo), abs=1e-9)
            drawn[k].append(v)
        assert info["layout"] == inside["layout"]  # the layout is the seed's own
    for k, (lo, hi) in ranges.items():  # spread over the shifted interval, not piled at one end
        assert np.ptp(drawn[k]) > 0.5 * shift * (hi - lo)


@pytest.mark.parametrize("bad", [-0.1, MAX_PHYSICS_SHIFT + 0.01, float("nan"), float("inf"), "0.3", True])
def test_a_bad_shift_is_refused_everywhere_before_anything_runs(bad, tmp_path):
    with pytest.raises(ValueError, match="physics_shift must be"):
        lowdim_env("dual_switch_toggle").reset(seed=0, options={"physics_shift": bad})
    with pytest.raises(ValueError, match="eval.physics_shift must be"):
        EvalConfig(physics_shift=bad)
    ran = []
    with pytest.raises(ValueError, match="physics_shift must be"):
        evaluate(lambda: ran.append(1), "dual_switch_toggle", [0], SimConfig(cameras=False), 0.0, physics_shift=bad)
    assert not ran  # no policy was even built


def test_an_override_out_of_range_is_a_config_error_naming_the_key():
    assert load_experiment("tiny", ["eval.physics_shift=0.3"]).eval.physics_shift == 0.3
    with pytest.raises((ConfigError, ValueError), match="eval.physics_shift must be between 0"):
        load_experiment("tiny", ["eval.physics_shift=-1"])


def test_the_lab_bounds_a_submitted_physics_shift():
    from backend.jobs.overrides import range_error

    assert range_error("eval.physics_shift", 0.3) is None and range_error("eval.physics_shift", 0) is None
    assert "must be >= 0 and <= 1" in range_error("eval.physics_shift", 1.5)
    assert "must be >= 0" in range_error("eval.physics_shift", -0.2)


@pytest.mark.parametrize("flag", ["-1", "1.5", "nan"])
def test_fardp_eval_refuses_a_bad_physics_shift_with_a_clear_message(flag, capsys):
    folder = "benchmarks/checkpoints/dual_switch_toggle/fardp"
    with pytest.raises(SystemExit, match="--physics-shift: eval.physics_shift must be between 0"):
        cli_main(["eval", "--policy", folder, "--task", "dual_switch_toggle", "--trials", "1",
                  "--physics-shift", flag, "--quiet"])


class _HoldStill:
    """A policy that keeps the start pose: the trial's physics and record are under test, not a policy."""

    def reset(self, seed=None):
        self.target = None

    def act(self, obs):
        if self.target is None:
            self.target = np.asarray(obs["tcp_pose"], dtype=float).copy()
        return PolicyStep(self.target, hold=1 / 30)


def test_each_trial_records_the_shift_it_ran_under_and_the_params_it_drew():
    sim = SimConfig(cameras=False, episode_seconds=0.2)
    cfg = {"eval": {"physics_shift": 0.3}}
    shifted = evaluate(_HoldStill, "dual_button_press", [40000, 40001], sim, 0.0, config=cfg, progress=False,
                       physics_shift=0.3)
    inside = evaluate(_HoldStill, "dual_button_press", [40000, 40001], sim, 0.0, progress=False)
    ranges = get_task("dual_button_press").param_ranges
    for rec, twin in zip(shifted, inside):
        row = trial_row(rec)
        assert row["physics_shift"] == 0.3 and rec.info["physics_shift"] == 0.3
        assert row["params"] == rec.info["params"] and all(v >= ranges[k][1] for k, v in row["params"].items())
        assert trial_row(twin)["physics_shift"] == 0.0
        assert all(ranges[k][0] <= v <= ranges[k][1] for k, v in twin.info["params"].items())
