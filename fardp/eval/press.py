"""What happened at the object in one trial, read off its traces: when the tool touched, in which mode and how
fast, when the object gave way, how far the policy kept pushing after that, and how close the load came to
the rating. These are the facts that tell an overload (the policy did not stop after the give) from a
timeout short of the object (it stopped before touching) without replaying the trial.

Every task pushes along +x (see :mod:`fardp.sim.tasks.base`), so one set of facts serves all three. Trials
recorded before the ``event`` / ``load`` channels existed give ``None`` for the facts that need them.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from fardp.records import MODES, TrialRecord

MODE_NAMES = {v: k for k, v in MODES.items()}
APPROACH_WINDOW_S = 0.1  # the tool's speed at contact is its mean speed over this long before touching
PUSH_ONSET_MM = 1.0  # the target "pushes on" after the event once it is this much further along +x


@dataclass
class PressFacts:
    seed: int | None
    outcome: str
    failure: str | None  # the failure detail where there is one (excess_force), else the category
    lane: str | None
    contact_t: float | None  # s, first contact with anything
    mode_at_contact: str | None  # "l" / "h": the mode of the policy call that was running at first contact
    approach_mm_s: float | None  # tool speed along +x just before first contact
    event_t: float | None  # s, the object gave way (click / toggle / tip)
    mode_at_event: str | None
    push_after_event_mm: float | None  # how much further the policy's target went along +x after the event
    push_onset_after_event_s: float | None  # when the target first went PUSH_ONSET_MM further (None: it never did)
    tick_after_event_s: float | None  # the first slow tick (a new chunk) after the event, for policies that report it
    peak_load: float | None  # N, the filtered load the overload rule checks
    peak_ratio: float | None  # peak load / the rating at that moment (> 1 is an overload)
    peak_after_event_s: float | None  # when the peak came, relative to the event (negative: before it)
    short_mm: float | None  # how far the tool's x stayed short of the contact point, for trials never touching

    def as_dict(self) -> dict:
        return asdict(self)


def outcome_key(record: TrialRecord) -> str:
    """'success', or the failure's detail when it has one (excess_force), else its category."""
    if record.outcome == "success":
        return "success"
    return (record.info or {}).get("failure_detail") or record.failure_category or "other"


def first_time(t: np.ndarray, flag: np.ndarray) -> float | None:
    """The time of the first sample of a 0/1 trace channel that is set (None: never)."""
    on = np.flatnonzero(flag > 0.5)
    return float(t[on[0]]) if len(on) else None


def _mode_at(record: TrialRecord, t: float | None) -> str | None:
    tr = record.traces.get("mode")
    if t is None or tr is None or not len(tr.t):
        return None
    i = int(np.searchsorted(tr.t, t, side="right")) - 1
    return MODE_NAMES.get(int(tr.values[max(i, 0)]))


def press_facts(record: TrialRecord) -> PressFacts:
    tr = record.traces
    t = tr["tcp_x"].t
    tcp_x, target_x = tr["tcp_x"].values, tr["target_x"].values
    contact_t = first_time(t, tr["contact"].values) if "contact" in tr else None
    approach = None
    if contact_t is not None:
        before = (t >= contact_t - APPROACH_WINDOW_S) & (t <= contact_t)
        if before.sum() >= 2:
            approach = 1000.0 * float((tcp_x[before][-1] - tcp_x[before][0]) / (t[before][-1] - t[before][0]))
    event_t = first_time(t, tr["event"].values) if "event" in tr else None
    push_after = onset = tick_after = None
    if event_t is not None:
        i = int(np.searchsorted(t, event_t))
        push_after = 1000.0 * float(np.max(target_x[i:]) - target_x[i])
        further = np.flatnonzero(1000.0 * (target_x[i:] - target_x[i]) >= PUSH_ONSET_MM)
        onset = float(t[i + further[0]] - event_t) if len(further) else None
        # did the push on start with a new chunk? (a fresh A_K drawn after the give, not the running chunk)
        if "slow_tick" in tr:
            st = tr["slow_tick"]
            later = st.t[(st.t > event_t) & (st.values > 0.5)]
            tick_after = float(later[0] - event_t) if len(later) else None
    peak_load = peak_ratio = peak_after = None
    if "load" in tr and "load_limit" in tr:
        load, limit = tr["load"].values, tr["load_limit"].values
        j = int(np.argmax(load))
        peak_load, peak_t, peak_limit = float(load[j]), float(t[j]), float(limit[j])
        physics_peak = (record.info or {}).get("peak_load")  # an overload ends the trial between two samples
        if physics_peak is not None and physics_peak > peak_load:
            peak_load, peak_t, peak_limit = float(physics_peak), float(record.duration_s), float(limit[-1])
        peak_ratio = peak_load / peak_limit
        peak_after = peak_t - event_t if event_t is not None else None
    short = None
    contact_x = (record.info.get("layout") or {}).get("contact")
    if contact_t is None and contact_x is not None:
        short = 1000.0 * float(contact_x[0] - np.max(tcp_x))
    return PressFacts(seed=record.seed, outcome=record.outcome,
                      failure=None if record.outcome == "success" else outcome_key(record),
                      lane=record.lane, contact_t=contact_t, mode_at_contact=_mode_at(record, contact_t),
                      approach_mm_s=approach, event_t=event_t, mode_at_event=_mode_at(record, event_t),
                      push_after_event_mm=push_after, push_onset_after_event_s=onset,
                      tick_after_event_s=tick_after, peak_load=peak_load, peak_ratio=peak_ratio,
                      peak_after_event_s=peak_after, short_mm=short)


def summarize_press(facts: list[PressFacts]) -> dict:
    """Per group (``success`` or the failure), the count and the medians of the numeric facts."""
    groups: dict[str, list[PressFacts]] = {}
    for f in facts:
        groups.setdefault("success" if f.outcome == "success" else str(f.failure), []).append(f)
    out = {}
    for name, fs in sorted(groups.items(), key=lambda kv: -len(kv[1])):
        row: dict = {"n": len(fs)}
        for key in ("approach_mm_s", "push_after_event_mm", "push_onset_after_event_s", "tick_after_event_s",
                    "peak_ratio", "peak_after_event_s", "short_mm"):
            vals = [getattr(f, key) for f in fs if getattr(f, key) is not None]
            row[f"{key}_median"] = float(np.median(vals)) if vals else None
        modes = [f.mode_at_contact for f in fs if f.mode_at_contact]
        row["mode_at_contact"] = {m: modes.count(m) for m in sorted(set(modes))}
        out[name] = row
    return out
