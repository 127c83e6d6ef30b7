"""A stochastic policy draws its own noise per trial: the rollout passes the trial seed to reset(seed=...).

Regression: the first runtimes re-seeded their generator with the policy seed at every reset, so all trials
of an evaluation drew the same A_K sequence (and, on the button task, the same lane for every seed)."""
import numpy as np
import pytest
import torch

from fardp.data.synthetic import SyntheticObsStream
from fardp.experiment import load_experiment
from fardp.policies.dp.model import DPModel
from fardp.policies.dp.runtime import DPPolicy
from fardp.policies.common.config import FARDPConfig
from fardp.policies.fardp.model import FARDPModel
from fardp.policies.fardp.runtime import FARDPPolicy
from fardp.policies.rdp.model import RDPModel
from fardp.policies.rdp.runtime import RDPPolicy
from tests.test_baselines_behaviour import identity_normalizer


def build(name):
    torch.manual_seed(0)
    if name == "fardp":
        model = FARDPModel(FARDPConfig(d_model=32, n_layers=2, n_heads=2, ffn_mult=2, gru_hidden=16), lowdim_dim=3)
        return FARDPPolicy(model, identity_normalizer(), mode_policy="l", ddim_steps=3, seed=5)
    cfg = load_experiment("tiny", ["baselines.dp.ddim_steps=3", "baselines.rdp.ddim_steps=3"])
    if name == "dp":
        return DPPolicy(DPModel.build(cfg, lowdim_dim=3, n_cameras=2), identity_normalizer(), seed=5)
    return RDPPolicy(RDPModel.build(cfg, lowdim_dim=3, n_cameras=2), identity_normalizer(), seed=5)


def first_targets(policy, steps=4):
    stream, t, out = SyntheticObsStream(0), 1.0, []
    for _ in range(steps):
        st = policy.act(stream.obs(t))
        out.append(st.target)
        t += st.hold
    return np.array(out)


@pytest.mark.parametrize("name", ["fardp", "dp", "rdp"])
def test_trials_draw_their_own_noise_and_a_seed_reproduces_a_trial(name):
    pol = build(name)
    pol.reset(seed=1)
    a = first_targets(pol)
    pol.reset(seed=2)
    b = first_targets(pol)
    pol.reset(seed=1)
    a_again = first_targets(pol)
    np.testing.assert_array_equal(a, a_again)  # a trial seed reproduces the trial
    assert np.abs(a - b).max() > 1e-6, "two trials with different seeds drew the same noise"
    pol.reset()  # no trial seed (the real robot): the generator continues, it does not restart
    c = first_targets(pol)
    assert np.abs(c - a).max() > 1e-6


def test_rollout_passes_the_trial_seed_to_the_policy():
    from fardp.sim.rollout import rollout

    seen = []

    class Spy:
        def reset(self, seed=None):
            seen.append(seed)

        def act(self, obs):
            from fardp.interfaces import PolicyStep
            return PolicyStep(target=obs["tcp_pose"], hold=0.5, info={"done": True})

    from fardp.sim.env import make_env
    env = make_env("dual_button_press")
    try:
        rollout(Spy(), env, latency=0.0, seed=17)
    finally:
        env.close()
    assert seen == [17]
