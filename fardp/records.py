"""Trial records: what one closed-loop trial (sim or real) produces, in the form the lab ingests.

A trial is metadata plus columnar traces: one channel = one float array with its timestamps.
``save``/``load`` write ``<name>.json`` (metadata) beside ``<name>.npz`` (traces), so a folder of
trials can be uploaded later without loss or duplicates (the ``uid`` is stable).
"""
from __future__ import annotations

import json
import uuid
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

OUTCOMES = ("success", "failure", "aborted")
FAILURE_CATEGORIES = ("lost_contact", "wrong_contact_location", "knocked_front_block", "timeout", "other")
LANES = ("right", "middle_right", "middle_left", "left")
# "rehearsal": the robot runtime on `--robot sim` (fardp deploy/collect), judged by the simulator. It has a source
# of its own so that a rehearsal never pools with the real robot's trials (nor with the sim eval harness's).
SOURCES = ("sim", "real", "rehearsal")
REHEARSAL = "rehearsal"
MODES = {"l": 0, "h": 1}  # numeric encoding of the frequency mode in the "mode" trace channel


HARNESS_CHANNELS = ("latency_s", "measured_latency_s")  # per-call channels the harness records itself


def policy_info(policy) -> dict:
    """What a trial records of the policy itself: FA-RDP's threshold tau as it ran (stage 2's config or a
    calibration), which the trial page draws against sigma, since the stored config holds only stage 2's.
    A policy held in one mode (``mode_policy`` "l" or "h") never compares sigma with tau, so it records none."""
    if getattr(policy, "mode_policy", "adaptive") != "adaptive":
        return {}
    tau = getattr(policy, "tau", None)
    return {"tau": float(tau)} if isinstance(tau, (int, float, np.integer, np.floating)) else {}


def call_channels(info: dict) -> dict[str, float]:
    """The per-call trace values in a ``PolicyStep.info``: numbers as they are, the string ``mode`` encoded by
    :data:`MODES`. Keys the harness records itself are skipped, so a policy reporting its own ``latency_s``
    cannot double a channel (and so lose it to the equal-length check)."""
    out = {}
    for k, v in (info or {}).items():
        if k in HARNESS_CHANNELS:
            continue
        if k == "mode" and isinstance(v, str):
            out[k] = float(MODES.get(v, -1))
        elif isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool):
            out[k] = float(v)
    return out


@dataclass
class Trace:
    t: np.ndarray  # (N,) seconds since trial start
    values: np.ndarray  # (N,) float

    def __post_init__(self):
        self.t = np.asarray(self.t, dtype=np.float64)
        self.values = np.asarray(self.values, dtype=np.float64)
        if self.t.shape != self.values.shape or self.t.ndim != 1:
            raise ValueError(f"trace t {self.t.shape} and values {self.values.shape} must be equal 1-D shapes")


@dataclass
class TrialRecord:
    task: str
    method: str
    outcome: str  # one of OUTCOMES
    source: str = "sim"
    seed: int | None = None
    failure_category: str | None = None  # one of FAILURE_CATEGORIES when outcome != success
    lane: str | None = None  # pre-contact lane, one of LANES (None if no contact was reached)
    duration_s: float = 0.0
    abort_reason: str | None = None
    info: dict = field(default_factory=dict)  # hidden params, latency summary, ...
    config: dict = field(default_factory=dict)  # the resolved config that produced the trial
    traces: dict[str, Trace] = field(default_factory=dict)
    uid: str = field(default_factory=lambda: uuid.uuid4().hex)

    def __post_init__(self):
        if self.outcome not in OUTCOMES:
            raise ValueError(f"outcome {self.outcome!r} not in {OUTCOMES}")
        if self.failure_category is not None and self.failure_category not in FAILURE_CATEGORIES:
            raise ValueError(f"failure_category {self.failure_category!r} not in {FAILURE_CATEGORIES}")
        if self.lane is not None and self.lane not in LANES:
            raise ValueError(f"lane {self.lane!r} not in {LANES}")
        if self.source not in SOURCES:
            raise ValueError(f"source {self.source!r} not in {SOURCES}")

    def meta(self) -> dict:
        d = asdict(self)
        d.pop("traces")
        return d

    def save(self, folder: str | Path, name: str | None = None) -> Path:
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        name = name or f"trial_{self.uid[:12]}"
        arrays = {}
        for ch, tr in self.traces.items():
            arrays[f"{ch}__t"] = tr.t
            arrays[f"{ch}__v"] = tr.values
        tmp = folder / f".{name}.npz.tmp"
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)
        tmp.replace(folder / f"{name}.npz")
        tmpj = folder / f".{name}.json.tmp"
        tmpj.write_text(json.dumps({**self.meta(), "channels": sorted(self.traces)}, default=_default))
        tmpj.replace(folder / f"{name}.json")  # the json appears last: a trial is complete once it exists
        return folder / f"{name}.json"

    @classmethod
    def load(cls, json_path: str | Path) -> "TrialRecord":
        json_path = Path(json_path)
        meta = json.loads(json_path.read_text())
        meta.pop("channels", None)
        z = np.load(json_path.with_suffix(".npz"))
        traces = {}
        for key in z.files:
            if key.endswith("__t"):
                ch = key[:-3]
                traces[ch] = Trace(z[key], z[f"{ch}__v"])
        return cls(**meta, traces=traces)


SUMMARY_FILE = "summary.json"  # what `fardp eval` writes beside the trials it ran: not a trial record


def load_trials(folder: str | Path) -> list[TrialRecord]:
    return [TrialRecord.load(p) for p in sorted(Path(folder).glob("*.json")) if p.name != SUMMARY_FILE]


def _default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o)}")
