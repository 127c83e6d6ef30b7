"""Per-call trace channels: a policy's own info never collides with the harness's latency channel."""
import numpy as np

from fardp.records import call_channels
from fardp.sim.rollout import rollout
from fardp.interfaces import PolicyStep
from fardp.sim.config import SimConfig
from fardp.sim.env import make_env


def test_call_channels_encode_mode_and_skip_harness_keys():
    ch = call_channels({"mode": "h", "sigma": np.float32(2.5), "latency_s": 0.3, "done": True, "note": "x"})
    assert ch == {"mode": 1.0, "sigma": 2.5}


class HoldPolicy:
    """Holds the start pose; reports its own latency_s like a careless policy would."""

    def reset(self, seed=None):
        self.pose = None

    def act(self, obs):
        self.pose = obs["tcp_pose"] if self.pose is None else self.pose
        return PolicyStep(target=self.pose, hold=0.1, info={"latency_s": 123.0, "mode": "l", "sigma": 1.0})


def test_rollout_keeps_its_latency_channel_when_a_policy_reports_one():
    env = make_env("dual_button_press", SimConfig(cameras=False, episode_seconds=1.0))
    rec = rollout(HoldPolicy(), env, latency=0.01, seed=0)
    env.close()
    assert {"latency_s", "mode", "sigma"} <= set(rec.traces)
    np.testing.assert_allclose(rec.traces["latency_s"].values, 0.01)  # the harness's value, not the policy's
