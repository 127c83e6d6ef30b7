"""The slow loop refreshes by the clock (paper: every 1 s), never by a count of control steps.

A policy call that takes longer than a control period must not stretch its chunk past the horizon: with a
fixed latency of 20, 33 and 60 ms charged per call, every chunking runtime (FA-RDP in mode l and mode h,
ImplicitRDP's multi-step DDIM in mode h, DP's open-loop chunks, RDP's latent chunks) refreshes every 1.0 s of sim time (within one
control step), and the chunk index executed never repeats within a chunk. A slow loop driven by
``exec_steps`` calls again would refresh every 30 x (1/30 s + latency) and repeat the last index."""
import numpy as np
import pytest
import torch

from fardp.data.synthetic import SyntheticObsStream
from fardp.data.windows import Normalizer
from fardp.experiment import load_experiment
from fardp.policies.dp.model import DPModel
from fardp.policies.dp.runtime import DPPolicy
from fardp.policies.common.config import FARDPConfig, TimingConfig
from fardp.policies.fardp.model import FARDPModel
from fardp.policies.fardp.runtime import FARDPPolicy
from fardp.policies.rdp.model import RDPModel
from fardp.policies.rdp.runtime import RDPPolicy


def tiny_model(seed=0):
    torch.manual_seed(seed)
    return FARDPModel(FARDPConfig(d_model=32, n_layers=2, n_heads=2, ffn_mult=2, gru_hidden=16), lowdim_dim=3)


def identity_normalizer():
    z9, o9 = np.zeros(9), np.ones(9)
    return Normalizer({"action": {"shift": z9, "scale": o9 * 0.1}, "proprio": {"shift": z9, "scale": o9},
                       "wrench": {"shift": np.zeros(6), "scale": np.ones(6)},
                       "lowdim": {"shift": np.zeros(3), "scale": np.ones(3)}})


def make(kind: str):
    if kind == "fardp_l":
        return FARDPPolicy(tiny_model(), identity_normalizer(), mode_policy="l", ddim_steps=2)
    if kind == "fardp_h":
        return FARDPPolicy(tiny_model(), identity_normalizer(), student=tiny_model(1), mode_policy="h")
    if kind == "implicit_rdp":  # its runtime: FA-RDP's pinned to mode h with k DDIM steps at every call
        return FARDPPolicy(tiny_model(), identity_normalizer(), mode_policy="h", h_steps=3)
    if kind == "dp":
        cfg = load_experiment("tiny", ["baselines.dp.ddim_steps=2"])
        torch.manual_seed(0)
        return DPPolicy(DPModel.build(cfg, lowdim_dim=3, n_cameras=2), identity_normalizer())
    if kind == "rdp":  # its slow latent chunk, decoded at 30 Hz against the newest wrench
        cfg = load_experiment("tiny")
        torch.manual_seed(0)
        return RDPPolicy(RDPModel.build(cfg, lowdim_dim=3, n_cameras=2), identity_normalizer())
    raise KeyError(kind)


def drive(policy, latency: float, seconds: float = 4.2, start: float = 1.0):
    """The evaluation harness's clock: each call costs ``latency`` of sim time, then its target is held."""
    stream, t, calls = SyntheticObsStream(0), start, []
    while t < start + seconds:
        st = policy.act(stream.obs(t))
        calls.append((t, bool(st.info["slow_tick"]), int(st.info["chunk_index"])))
        t += latency + st.hold
    return calls


@pytest.mark.parametrize("latency", [0.020, 0.033, 0.060])
@pytest.mark.parametrize("kind", ["fardp_l", "fardp_h", "implicit_rdp", "dp", "rdp"])
def test_chunks_refresh_every_second_of_sim_time_and_never_repeat_an_index(kind, latency):
    policy = make(kind)
    calls = drive(policy, latency)
    ticks = [t for t, tick, _ in calls if tick]
    step = latency + (0.1 if kind in ("fardp_l", "dp") else 1 / 30)  # one control step of sim time
    gaps = np.diff(ticks)
    assert len(gaps) >= 3, ticks
    assert np.all(np.abs(gaps - 1.0) <= step + 1e-9), gaps  # every 1.0 s, within one step
    chunk: list[int] = []
    for _, tick, idx in calls:  # within a chunk the executed index only moves forward
        if tick:
            chunk = []
        assert not chunk or idx > chunk[-1], (kind, latency, chunk, idx)
        chunk.append(idx)


def test_at_the_nominal_rate_the_clock_gives_h_e_calls_per_chunk():
    """With no latency the clock rule and Alg. 1's count agree: 10 calls in mode l, 30 in mode h."""
    for kind, h_e in (("fardp_l", 10), ("fardp_h", 30)):
        calls = drive(make(kind), 0.0, seconds=3.05)
        ticks = [i for i, (_, tick, _) in enumerate(calls) if tick]
        assert np.all(np.diff(ticks) == h_e), (kind, ticks)


def test_a_timing_whose_window_overruns_the_horizon_is_refused():
    with pytest.raises(ValueError, match="horizon"):
        TimingConfig(exec_h=46)
