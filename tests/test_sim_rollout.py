"""The latency-faithful rollout harness: inference time is paid in simulated time."""
import time

import numpy as np
import pytest

from fardp.data.episodes import EpisodeDataset, EpisodeDatasetWriter
from fardp.recorder import MultiRateRecorder
from fardp.eval import rollout
from fardp.records import TrialRecord
from fardp.interfaces import PolicyStep
from fardp.sim.demonstrator import ScriptedDemonstrator
from sim_helpers import lowdim_env

Q = np.array([1.0, 0, 0, 0])


class StepResponse:
    """Asks for a target 5 cm ahead once it observes t >= 0.5 s; reports a numeric info channel."""

    def __init__(self, sleep_s: float = 0.0):
        self.sleep_s = sleep_s

    def reset(self, seed=None):
        self.start = None

    def act(self, obs):
        if self.sleep_s:
            time.sleep(self.sleep_s)
        if self.start is None:
            self.start = obs["tcp_pose"].copy()
        target = self.start.copy()
        if obs["t"] >= 0.5:
            target[0] += 0.05
        return PolicyStep(target=target, hold=1 / 30, info={"sigma": 2.0 + obs["t"], "mode": "h", "note": "x"})


def _reaction_time(trial: TrialRecord) -> float:
    """First time the commanded target moved by more than 1 mm."""
    tx = trial.traces["target_x"]
    moved = np.nonzero(np.abs(tx.values - tx.values[0]) > 1e-3)[0]
    return float(tx.t[moved[0]])


def test_larger_latency_delays_the_reaction_in_sim_time():
    env = lowdim_env("dual_button_press", episode_seconds=1.5)
    times = {}
    for lat in (0.0, 0.05, 0.2):
        trial = rollout(StepResponse(), env, latency=lat, seed=0)
        times[lat] = _reaction_time(trial)
        assert trial.traces["latency_s"].values == pytest.approx(lat)
    assert times[0.0] < times[0.05] < times[0.2]
    for lat, t in times.items():
        # the new target can only take effect once the policy has seen t >= 0.5 and finished thinking;
        # a sequential policy also sees the world only every (latency + hold) seconds
        assert 0.5 + lat - 0.011 <= t <= 0.5 + 2 * lat + 1 / 30 + 0.02, (lat, t)
    # a latency model (callable) for reproducible runs, e.g. slower in one mode than another
    trial = rollout(StepResponse(), env, latency=lambda obs, step: 0.1 if step.info["mode"] == "h" else 0.0, seed=0)
    assert 0.6 - 0.011 <= _reaction_time(trial) <= 0.5 + 0.2 + 1 / 30 + 0.02


def test_measured_latency_is_the_wall_clock_of_act():
    env = lowdim_env("dual_button_press", episode_seconds=1.2)
    trial = rollout(StepResponse(sleep_s=0.03), env, latency="measured", seed=0)
    lat = trial.traces["latency_s"].values
    assert lat.min() >= 0.03 and trial.info["latency_mean_s"] >= 0.03
    assert _reaction_time(trial) >= 0.5 + 0.03
    with pytest.raises(ValueError, match="latency"):
        rollout(StepResponse(), env, latency="fast", seed=0)


def test_trial_record_traces_and_recorder_feed(tmp_path):
    env = lowdim_env("dual_box_flip")
    rec = MultiRateRecorder()
    trial = rollout(ScriptedDemonstrator(env, lane="middle_left", seed=0), env, latency=0.02, seed=3, recorder=rec,
                    method="scripted")
    assert trial.outcome == "success" and trial.failure_category is None and trial.lane == "middle_left"
    for ch in ("tcp_x", "tcp_y", "tcp_z", "cmd_x", "cmd_y", "cmd_z", "fx", "fy", "fz", "tx", "ty", "tz",
               "contact", "latency_s", "phase"):
        assert ch in trial.traces, ch
    assert trial.traces["contact"].values.max() == 1.0
    assert trial.duration_s == pytest.approx(trial.traces["tcp_x"].t[-1], abs=0.04)
    # the commanded pose differs from the policy target by -lambda * f during contact (force compensation)
    tr = trial.traces
    in_contact = tr["contact"].values > 0
    assert np.abs(tr["cmd_x"].values - tr["target_x"].values)[in_contact].max() > 1e-4
    # save/load keeps everything
    path = trial.save(tmp_path)
    back = TrialRecord.load(path)
    np.testing.assert_array_equal(back.traces["fx"].values, trial.traces["fx"].values)
    # what the recorder collected is a valid episode
    name = rec.write(EpisodeDatasetWriter(tmp_path / "r.zarr", task="dual_box_flip"), attrs={"seed": 3})
    ep = EpisodeDataset(tmp_path / "r.zarr").load(name)
    assert ep.duration == pytest.approx(trial.duration_s, abs=0.11)  # the 10 Hz streams end up to 0.1 s early
    # the PolicyStep info channel of a policy: numeric values and the mode become channels
    trial = rollout(StepResponse(), lowdim_env("dual_button_press", episode_seconds=0.5), latency=0.0, seed=0)
    assert "sigma" in trial.traces and "mode" in trial.traces and "note" not in trial.traces
    assert set(trial.traces["mode"].values) == {1.0}
