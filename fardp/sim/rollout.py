"""Latency-faithful closed-loop rollouts: a policy evaluated in sim pays for its inference time.

Each policy call is timed (or its latency is taken from a model); the simulator then runs on for that
long under the *previous* target, exactly as the robot keeps executing the last command while the
policy thinks, and only then is the new target applied for its ``hold``. A slow sampler therefore
reacts late, as on the robot. Returns a :class:`fardp.records.TrialRecord` with per-step traces.
"""
from __future__ import annotations

import time
from typing import Callable, Union

import numpy as np

from fardp.records import Trace, TrialRecord, call_channels, policy_info
from fardp.interfaces import Policy

# "measured": wall clock of each act(); a float: that many seconds every call; a callable
# (obs, step) -> seconds: a latency model (e.g. fardp.eval.latency.ProfileLatency, drawn per trial from a
# committed profile), for reproducible runs. A model with ``reset(seed)`` is reseeded by each trial's seed.
LatencyModel = Union[str, float, Callable]


def _latency(latency: LatencyModel, measured: float, obs: dict, step) -> float:
    if latency == "measured":
        return measured
    if callable(latency):
        return float(latency(obs, step))
    if isinstance(latency, (int, float)):
        return float(latency)
    raise ValueError(f"latency must be 'measured', seconds, or a callable (obs, step) -> seconds; got {latency!r}")


def rollout(policy: Policy, env, latency: LatencyModel = "measured", *, seed: int | None = None,
            options: dict | None = None, method: str = "policy", recorder=None, config: dict | None = None
            ) -> TrialRecord:
    """Run one trial of ``policy`` on ``env`` until success, failure or the time limit."""
    obs, info = env.reset(seed=seed, options=options)
    if recorder is not None:
        recorder.reset()
        env.attach_recorder(recorder)  # starts with the t = 0 samples the reset took
    policy.reset(seed=seed)
    if hasattr(latency, "reset"):
        latency.reset(seed)  # a profile's draws depend on the trial's seed, never on the machine's load
    # latency_s: what the sim charged; measured_latency_s: the wall clock of the same call, kept beside it
    calls: dict[str, list] = {"latency_s": [], "measured_latency_s": []}
    call_t: list[float] = []
    done = False
    while not done:
        t0 = time.perf_counter()
        step = policy.act(obs)
        measured = time.perf_counter() - t0
        lat = max(_latency(latency, measured, obs, step), 0.0)
        call_t.append(float(obs["t"]))
        calls["latency_s"].append(lat)
        calls["measured_latency_s"].append(measured)
        for k, v in call_channels(step.info).items():
            calls.setdefault(k, []).append(v)
        if lat > 0:
            env.advance(lat)  # the previous target keeps being applied while the policy thinks
        obs, _, terminated, truncated, info = env.step(step)
        # a policy that says it is done ends a decided trial even when the env would let it run on
        done = terminated or truncated or (env.outcome.done and bool((step.info or {}).get("done")))
    if recorder is not None:
        env.attach_recorder(None)
    return _record(env, info, method, seed, calls, call_t, config or {}, policy_info(policy))


def _record(env, info: dict, method: str, seed, calls: dict, call_t: list, config: dict, extra: dict) -> TrialRecord:
    tr = env.trace()
    t = tr.pop("t")
    traces = {k: Trace(t, v) for k, v in tr.items()}
    for k, vals in calls.items():
        if len(vals) == len(call_t):  # channels a policy reports on every call
            traces[k] = Trace(np.asarray(call_t), np.asarray(vals))
    lat, wall = np.asarray(calls["latency_s"]), np.asarray(calls["measured_latency_s"])
    return TrialRecord(
        task=env.task.name, method=method, outcome="success" if info["success"] else "failure", source="sim",
        seed=env.seed, failure_category=None if info["success"] else info["failure_category"],
        lane=info["lane"], duration_s=float(info["t"]),
        # the hidden parameters and the physics shift they were drawn under: what the trial ran
        info={"params": info["params"], "physics_shift": info["physics_shift"], "layout": info["layout"],
              "failure_detail": info["failure_detail"],
              "latency_mean_s": float(lat.mean()) if len(lat) else 0.0,
              "latency_max_s": float(lat.max()) if len(lat) else 0.0, "policy_calls": len(lat),
              "latency_charged_median_ms": float(np.median(lat) * 1e3) if len(lat) else 0.0,
              "latency_measured_median_ms": float(np.median(wall) * 1e3) if len(wall) else 0.0,
              # at the physics rate: an overload ends the trial between two 30 Hz trace samples
              "peak_load": float(env.outcome.peak_filtered_force), **extra},
        config=config, traces=traces)
