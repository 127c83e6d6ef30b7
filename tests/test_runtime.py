"""FA-RDP's runtime (Alg. 1): caching is exact, mode selection follows sigma, horizons are 10 / 30 steps."""
import numpy as np
import pytest
import torch

from fardp.data.synthetic import SyntheticObsStream as FakeStream
from fardp.data.windows import Normalizer
from fardp.policies.common.config import FARDPConfig
from fardp.policies.fardp.model import FARDPModel
from fardp.policies.fardp.runtime import FARDPPolicy


def tiny(seed=0):
    torch.manual_seed(seed)
    cfg = FARDPConfig(d_model=32, n_layers=2, n_heads=2, ffn_mult=2, gru_hidden=16)
    return FARDPModel(cfg, lowdim_dim=3)


def identity_normalizer():
    z9, o9 = np.zeros(9), np.ones(9)
    return Normalizer({"action": {"shift": z9, "scale": o9 * 0.1}, "proprio": {"shift": z9, "scale": o9},
                       "wrench": {"shift": np.zeros(6), "scale": np.ones(6)},
                       "lowdim": {"shift": np.zeros(3), "scale": np.ones(3)}})


class ConstSigma(torch.nn.Module):
    def __init__(self, value):
        super().__init__()
        self.value = value

    def sigma(self, tokens):
        return torch.full((tokens.shape[0],), float(self.value))


def run(policy, seconds, start=1.0):
    stream, t, steps = FakeStream(), start, []
    while t < start + seconds - 1e-9:
        st = policy.act(stream.obs(t))
        steps.append(st)
        t += st.hold
    return steps


@pytest.mark.parametrize("sigma,mode", [(2.0, "l"), (10.0, "h")])
def test_mode_follows_sigma_and_horizons(sigma, mode):
    pol = FARDPPolicy(tiny(), identity_normalizer(), indicator=ConstSigma(sigma), student=tiny(1), tau=3.5)
    steps = run(pol, 3.0)
    assert {s.info["mode"] for s in steps} == {mode}
    ticks = [i for i, s in enumerate(steps) if s.info["slow_tick"]]
    horizon = 10 if mode == "l" else 30
    assert np.all(np.diff(ticks) == horizon), ticks
    assert steps[1].hold == pytest.approx(0.1 if mode == "l" else 1 / 30)


def test_mode_switches_when_sigma_crosses_tau():
    ind = ConstSigma(1.0)
    pol = FARDPPolicy(tiny(), identity_normalizer(), indicator=ind, student=tiny(1), tau=3.5)
    stream = FakeStream()
    modes, t = [], 1.0
    for _ in range(10):
        modes.append(pol.act(stream.obs(t)).info["mode"])
        t += 0.1
    ind.value = 5.0  # sigma rises (contact): the next slow tick selects the high-frequency sampler
    for _ in range(3):
        st = pol.act(stream.obs(t))
        modes.append(st.info["mode"])
        t += st.hold
    assert modes[:10] == ["l"] * 10 and modes[10:] == ["h"] * 3


@pytest.mark.parametrize("mode", ["l", "h"])
def test_cached_step_equals_recompute_from_scratch(mode):
    teacher, student = tiny(), tiny(1)
    nz = identity_normalizer()
    pol = FARDPPolicy(teacher, nz, indicator=ConstSigma(1.0 if mode == "l" else 9.0), student=student, tau=3.5)
    stream = FakeStream(3)
    t, first = 1.0, None
    for i in range(5):
        obs = stream.obs(t)
        if i == 0:
            first = obs
        st = pol.act(obs)
        t += st.hold
    # recompute step 4 from scratch: fresh slow encoding of the tick's observation, fresh force tokens
    c = pol.chunk
    net = student if mode == "h" else teacher
    batch, t0, ref = pol.adapter.slow_batch(first)
    n = pol.prefix_length(c, obs["t"])
    with torch.no_grad():
        ctx = net.encode_slow(batch)
        f = net.encode_force(ctx, pol.adapter.wrench(obs, c.t_start, mode, n), mode, n)
        a = net.sample(f, c.a_K[:, :n], mode, 1 if mode == "h" else pol.ddim_steps)
    from fardp.geometry import absolute_pose

    expect = absolute_pose(ref, nz.unnormalize("action", a[0, -1]).numpy().astype(np.float64))
    np.testing.assert_allclose(st.target, expect, atol=1e-6)
    assert n == pol.tm.now_index(mode) + 4 + pol.tm.latency(mode) + 1  # Alg. 1's prefix h_o + i + l at i = 4


def test_same_seed_same_actions_and_latency_reported():
    a = [s.target for s in run(FARDPPolicy(tiny(), identity_normalizer(), mode_policy="l", seed=4), 0.5)]
    pb = FARDPPolicy(tiny(), identity_normalizer(), mode_policy="l", seed=4)
    b = run(pb, 0.5)
    np.testing.assert_allclose(a, [s.target for s in b])
    assert all(s.info["inference_s"] > 0 for s in b)
