"""The latency a policy call is charged in sim: measured wall clock, a fixed number of seconds, or a
**latency profile** measured once per method on a quiet machine (protocol v2).

Wall-clock latency on a shared 2-core machine depends on the day's load (ImplicitRDP's median step was 20, 33
and 23 ms on three runs), so rows made on different days paid different delays. Under the profile, each
call is charged a draw from its method's committed distribution for its kind of call (a slow tick or a control
step, per mode), with a generator seeded by the trial's seed: two runs of one policy on any machine pay the
same delays. The wall-clock latency is still recorded beside the charged one.

Profile file (``benchmarks/results/latency_profile.json``, made by ``benchmarks/latency_profile.py``)::

    {"machine": "...", "commit": "...", "measured": "...",
     "methods": {"fardp": {"tick_l": {"n": 300, "median_ms": 21.0, "quantiles_ms": [101 values]}, ...}, ...}}
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Callable, Union

import numpy as np

DEFAULT_PROFILE = Path(__file__).resolve().parents[2] / "benchmarks" / "results" / "latency_profile.json"
QUANTILES = np.linspace(0.0, 1.0, 101)  # the stored inverse CDF: 101 points, 0th to 100th percentile
PROFILE_STREAM = 7  # np.random.default_rng([trial seed, PROFILE_STREAM]): disjoint from the env's streams

LatencySpec = Union[str, float, None, Callable]  # "measured" | "profile" | seconds | callable | None (= measured)


def call_kind(info: dict | None) -> str:
    """What a call did, as the profile knows it: ``tick_<mode>`` (a slow tick: encode, indicator, first call)
    or ``step_<mode>`` (a control step inside a chunk); ``step`` for a policy that reports no mode."""
    info = info or {}
    mode = info.get("mode")
    head = "tick" if float(info.get("slow_tick", 0.0) or 0.0) > 0.5 else "step"
    return f"{head}_{mode}" if isinstance(mode, str) else head


class ProfileLatency:
    """A latency model ``(obs, step) -> seconds`` that draws from a method's profile; ``reset(seed)`` seeds it
    per trial (the rollout calls it), so the charged delays depend on the seed and the calls alone."""

    def __init__(self, method: str, kinds: dict[str, dict]):
        if not kinds:
            raise ValueError(f"the latency profile has no entries for method {method!r}")
        self.method = method
        self.inverse_cdf = {k: np.asarray(v["quantiles_ms"], dtype=np.float64) / 1e3 for k, v in kinds.items()}
        self.rng = np.random.default_rng([0, PROFILE_STREAM])

    def reset(self, seed: int | None) -> None:
        self.rng = np.random.default_rng([0 if seed is None else int(seed), PROFILE_STREAM])

    def seconds(self, kind: str) -> float:
        q = self.inverse_cdf.get(kind)
        if q is None:  # e.g. "step" for a policy profiled with modes: fall back on the closest known kind
            q = self.inverse_cdf.get(_fallback(kind, self.inverse_cdf))
        return float(np.interp(self.rng.random(), QUANTILES, q))

    def __call__(self, obs: dict, step) -> float:
        return self.seconds(call_kind(getattr(step, "info", None)))


def _fallback(kind: str, known: dict) -> str:
    head = kind.split("_")[0]
    for k in known:
        if k.split("_")[0] == head:
            return k
    return next(iter(known))


class LatencyProfile:
    def __init__(self, data: dict, path: Path | None = None):
        self.data, self.path = data, path

    @classmethod
    def load(cls, path: str | Path | None = None) -> "LatencyProfile":
        path = Path(path) if path else DEFAULT_PROFILE
        if not path.exists():
            raise FileNotFoundError(f"no latency profile at {path}: make one with benchmarks/latency_profile.py, "
                                    f"or evaluate with eval.latency=measured or a fixed number of seconds")
        return cls(json.loads(path.read_text()), path)

    def sha256(self) -> str | None:
        """The profile file's hash, recorded with every table row charged from it."""
        import hashlib

        return hashlib.sha256(self.path.read_bytes()).hexdigest() if self.path else None

    @property
    def methods(self) -> list[str]:
        return sorted(self.data.get("methods", {}))

    def model(self, method: str) -> ProfileLatency:
        """The profile of a method; a label such as ``fardp-l`` or ``fardp_eq3`` uses its base method's."""
        methods = self.data.get("methods", {})
        for name in (method, method.split("-")[0], method.split("@")[0]):
            if name in methods:
                return ProfileLatency(name, methods[name])
        raise KeyError(f"the latency profile {self.path} has no method {method!r} (it has: {', '.join(self.methods)}); "
                       "measure it with benchmarks/latency_profile.py --methods " + method)

    def median_ms(self, method: str, kind: str) -> float | None:
        entry = self.data.get("methods", {}).get(method, {}).get(kind)
        return None if entry is None else float(entry["median_ms"])


# run-time options that change how many network calls a control step makes: the profile timed each method as
# configured, so under it a changed count would be charged at the configured count's cost
CALL_COUNT_OPTIONS = ("ddim_steps", "h_steps")


def check_profile_fits(latency: LatencySpec, runtime: dict) -> None:
    """Raise ValueError when ``latency`` is the profile and ``runtime`` sets an option that changes the calls
    per step (``CALL_COUNT_OPTIONS``): such a variant needs ``measured`` latency or a fixed cost."""
    changed = [k for k in CALL_COUNT_OPTIONS if runtime.get(k) is not None]
    if latency == "profile" and changed:
        raise ValueError(f"{changed[0]} changes what a call costs, and the latency profile timed the method as "
                         "configured: use latency 'measured' (one thread, pinned core) or a number of seconds")


def parse_latency(text: str | float | None) -> LatencySpec:
    """A latency setting as written in a config or on a command line: ``measured``, ``profile``, or seconds."""
    if text is None or isinstance(text, (int, float)):
        return text
    t = str(text).strip().lower()
    if t in ("", "measured", "none"):
        return "measured"
    if t == "profile":
        return "profile"
    try:
        value = float(t)
    except ValueError:
        raise ValueError(f"latency must be 'measured', 'profile' or a number of seconds, got {text!r}") from None
    if not np.isfinite(value) or value < 0:
        raise ValueError(f"latency must be a finite number of seconds >= 0, got {text!r}")
    return value


def latency_model(spec: LatencySpec, method: str, profile_path: str | Path | None = None):
    """The rollout's latency model for a setting: 'measured' (wall clock), a fixed float, or a profile draw."""
    spec = parse_latency(spec) if not callable(spec) else spec
    if spec is None or spec == "measured":
        return "measured"
    if spec == "profile":
        return LatencyProfile.load(profile_path).model(method)
    return spec


def describe(spec: LatencySpec) -> str:
    spec = parse_latency(spec) if not callable(spec) else spec
    if spec in (None, "measured"):
        return "measured"
    return "profile" if spec == "profile" else f"fixed {float(spec) * 1e3:g} ms"
