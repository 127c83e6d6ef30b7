"""Per-trial result lines (protocol v2): one JSON line per trial of a table cell, small enough to commit, so
that two cells can be compared seed by seed (McNemar) and a claim re-tested without rerunning anything.

A cell's file is JSONL: the first line is ``{"header": {...}}`` (task, method, config, demos hash, commit,
latency model, seed block), every other line one trial (:func:`trial_row`).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from fardp.records import MODES, TrialRecord

ROW_FIELDS = ("task", "method", "seed", "success", "failure_category", "failure_detail", "lane", "first_mode",
              "pre_contact_l_share", "sigma_pre_contact_mean", "sigma_in_contact_mean", "latency_charged_median_ms",
              "latency_measured_median_ms", "duration_s", "tau")


def first_contact_time(record: TrialRecord) -> float:
    """Seconds into the trial of the first sample with the contact flag set (inf: never touched)."""
    from fardp.eval.press import first_time

    c = record.traces.get("contact")
    t = None if c is None else first_time(c.t, c.values)
    return np.inf if t is None else t


def _mean(values) -> float | None:
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    return float(values.mean()) if len(values) else None


def _median_ms(record: TrialRecord, channel: str) -> float | None:
    tr = record.traces.get(channel)
    return float(np.median(tr.values) * 1e3) if tr is not None and len(tr.values) else None


def trial_row(record: TrialRecord, method: str | None = None) -> dict:
    """What a table keeps of one trial: outcome, lane, modes and sigma around the first contact, latency."""
    t_contact = first_contact_time(record)
    mode, sigma = record.traces.get("mode"), record.traces.get("sigma")
    first_mode = l_share = None
    if mode is not None and len(mode.t):
        first_mode = "l" if mode.values[0] == MODES["l"] else "h"
        pre = mode.values[mode.t < t_contact]
        l_share = float(np.mean(pre == MODES["l"])) if len(pre) else None
    sig_pre = sig_in = None
    if sigma is not None and len(sigma.t):
        sig_pre = _mean(sigma.values[sigma.t < t_contact])
        c = record.traces.get("contact")
        if c is not None and len(c.t):
            idx = np.clip(np.searchsorted(c.t, sigma.t, side="right") - 1, 0, len(c.t) - 1)
            sig_in = _mean(sigma.values[c.values[idx] > 0.5])
    info = record.info or {}
    return {
        "task": record.task, "method": method or record.method, "seed": record.seed,
        "success": record.outcome == "success", "failure_category": record.failure_category,
        "failure_detail": info.get("failure_detail"), "lane": record.lane, "first_mode": first_mode,
        "pre_contact_l_share": l_share, "sigma_pre_contact_mean": sig_pre, "sigma_in_contact_mean": sig_in,
        "latency_charged_median_ms": _median_ms(record, "latency_s"),
        "latency_measured_median_ms": _median_ms(record, "measured_latency_s"),
        "duration_s": record.duration_s, "tau": info.get("tau"),
    }


def write_cell(path: str | Path, header: dict, rows: list[dict]) -> Path:
    """Write a cell's JSONL atomically (header line first)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".jsonl.tmp")
    with open(tmp, "w") as f:
        f.write(json.dumps({"header": header}, default=_plain) + "\n")
        for r in rows:
            f.write(json.dumps(r, default=_plain) + "\n")
    tmp.replace(path)
    return path


def read_cell(path: str | Path) -> tuple[dict, list[dict]]:
    """(header, trial rows) of a cell's JSONL."""
    header, rows = {}, []
    for line in Path(path).read_text().splitlines():
        if not line.strip():
            continue
        d = json.loads(line)
        if "header" in d and len(d) == 1:
            header = d["header"]
        else:
            rows.append(d)
    return header, rows


def _plain(o):
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o)}")
