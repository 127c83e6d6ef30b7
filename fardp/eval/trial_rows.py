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
              "latency_measured_median_ms", "duration_s", "tau", "physics_shift", "params")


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


def _charged(record: TrialRecord) -> dict:
    """The charged latency of one trial's policy calls beyond its median: mean, 90th and 99th percentile of a
    call (ms) and the trial's charged compute, the sum over its calls (s); None without calls."""
    tr = record.traces.get("latency_s")
    v = None if tr is None else np.asarray(tr.values, dtype=float)
    if v is None or not len(v):
        return {k: None for k in CHARGED_FIELDS}
    return {"latency_charged_mean_ms": float(v.mean() * 1e3),
            "latency_charged_p90_ms": float(np.percentile(v, 90) * 1e3), "latency_charged_p99_ms": float(np.percentile(v, 99) * 1e3), "compute_charged_s": float(v.sum())}


CHARGED_FIELDS = ("latency_charged_mean_ms", "latency_charged_p90_ms", "latency_charged_p99_ms", "compute_charged_s")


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
        **_charged(record), "duration_s": record.duration_s, "tau": info.get("tau"),
        # the hidden parameters the trial drew and the shift they were drawn under (0: the training range; a
        # record written before the shift existed ran in it)
        "physics_shift": info.get("physics_shift", 0.0), "params": info.get("params"),
    }


def records_cell(records: list[TrialRecord], task: str, row: str, method: str, train_seed: int,
                 config: dict | None = None, **provenance) -> tuple[dict, list[dict]]:
    """(header, lines) of the cell its trial records make, in seed order: the header names the task, row, method,
    training seed, block and seeds, the config the trials ran under (the first record's; ``config`` where it holds
    none), its latency model (with the profile's sha256 under ``profile``), the τ, and ``provenance`` (commits, where
    it ran); each line is :func:`trial_row` naming its row and training seed. What a lab campaign's export
    (``fardp-lab campaign export-cells``) and ``fardp eval --cell`` both commit."""
    from fardp.eval.latency import LatencyProfile
    from fardp.seeds import block_of

    records = sorted(records, key=lambda r: r.seed)
    ran = (records[0].config if records else None) or config or {}
    latency = (ran.get("eval") or {}).get("latency")
    header = {"task": task, "row": row, "method": method, "registered_method": method, "train_seed": train_seed,
              "block": block_of(records[0].seed) if records else None,
              "seeds": [records[0].seed, records[-1].seed] if records else [], "latency": latency,
              "tau": records[0].info.get("tau") if records else None, **provenance, "config": ran}
    if latency == "profile":
        header["latency_profile_sha256"] = LatencyProfile.load((ran.get("eval") or {}).get("latency_profile")
                                                               or None).sha256()
    return header, [{**trial_row(r, row), "row": row, "train_seed": train_seed} for r in records]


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


class CellFormatError(ValueError):
    """A cell file that cannot be read as one: the message names the file, the line (1-based) and the field."""

    def __init__(self, path, line: int | None, field: str | None, message: str):
        self.path, self.line, self.field = str(path), line, field
        where = str(path) + (f", line {line}" if line else "") + (f", field {field!r}" if field else "")
        super().__init__(f"{where}: {message}")


def read_cell_lines(path: str | Path) -> tuple[dict, list[tuple[int, dict]]]:
    """(header, [(line number, trial row)]) of a cell's JSONL; a line that is not a JSON object, or a header that
    is not one, is a :class:`CellFormatError` naming its line."""
    header, rows = {}, []
    try:
        text = Path(path).read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise CellFormatError(path, None, None, "not UTF-8 text, so not a cell file") from None
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            d = json.loads(line)
        except json.JSONDecodeError as e:
            raise CellFormatError(path, number, None, f"not a JSON line ({e.msg} at column {e.colno})") from None
        except ValueError:  # an integer of more than 4,300 digits
            raise CellFormatError(path, number, None, "a number too long to be a trial's") from None
        except RecursionError:
            raise CellFormatError(path, number, None, "nested too deeply to be a trial line") from None
        if not isinstance(d, dict):
            raise CellFormatError(path, number, None, f"a trial line is a JSON object, not a {type(d).__name__}")
        if "header" in d and len(d) == 1:
            if not isinstance(d["header"], dict):
                raise CellFormatError(path, number, "header", "the header is a JSON object")
            header = d["header"]
        else:
            rows.append((number, d))
    return header, rows


def read_cell(path: str | Path) -> tuple[dict, list[dict]]:
    """(header, trial rows) of a cell's JSONL."""
    header, rows = read_cell_lines(path)
    return header, [row for _, row in rows]


TEXT_FIELDS = ("task", "method", "failure_category", "failure_detail", "lane", "first_mode")
NUMBER_FIELDS = ("pre_contact_l_share", "sigma_pre_contact_mean", "sigma_in_contact_mean",
                 "latency_charged_median_ms", "latency_measured_median_ms", "duration_s", "tau",
                 "physics_shift") + CHARGED_FIELDS


def check_row(row: dict, path, line: int) -> dict:
    """``row`` if its fields have the types :func:`trial_row` writes, strictly: ``success`` a JSON boolean (never
    the string "false" or the number 0, which ``bool()`` would call true or false by accident), ``seed`` an integer
    of 64 bits, text fields strings or null, the summaries finite numbers or null. Else a CellFormatError naming
    the file, line and field."""
    def bad(field, message):
        return CellFormatError(path, line, field, message)

    for field in ("success", "seed"):
        if field not in row:
            raise bad(field, "missing (every trial line has success and seed)")
    if not isinstance(row["success"], bool):
        raise bad("success", f"must be true or false, not {_shown(row['success'])}")
    seed = row["seed"]
    if isinstance(seed, bool) or not isinstance(seed, int) or not -(2**63) <= seed < 2**63:
        raise bad("seed", f"must be an integer of 64 bits, not {_shown(seed)}")
    for field in TEXT_FIELDS:
        if row.get(field) is not None and not isinstance(row[field], str):
            raise bad(field, f"must be text or null, not {_shown(row[field])}")
    for field in NUMBER_FIELDS:
        v = row.get(field)
        if v is None:
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(float(v)):
            raise bad(field, f"must be a finite number or null, not {_shown(v)}")
    if row.get("duration_s") is not None and row["duration_s"] < 0:
        raise bad("duration_s", f"must not be negative, not {_shown(row['duration_s'])}")
    return row


def _shown(value) -> str:
    text = json.dumps(value) if not isinstance(value, float) or np.isfinite(value) else str(value)
    kind = {str: "a string", bool: "a boolean", int: "an integer", float: "a number", list: "a list",
            dict: "an object", type(None): "null"}.get(type(value), type(value).__name__)
    return (text if len(text) <= 40 else text[:37] + "...") + f" ({kind})"


def _plain(o):
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o)}")
