"""The on-disk upload queue of deployed trials: every trial is saved to ``pending/`` first, uploaded
when the lab answers, then moved to ``uploaded/``. The lab deduplicates on the trial's ``uid``, so a
trial whose upload succeeded but whose move did not (a crash, a lost response) is simply sent again
and comes back as a repeat; nothing is ever stored twice, and an offline robot loses nothing.

Outcomes of one upload are told apart, so that one bad trial never blocks the others:

- stored, or already there: moved to ``uploaded/``;
- refused for good (the lab answered 400, 409, 413 or 422: this trial will never be accepted as it is):
  moved to ``rejected/`` with ``<name>.rejected.json`` saying why, and the queue goes on;
- anything else (5xx, the network, a timeout, 429): retried with exponential backoff, and if the lab
  stays away the trial and the rest stay pending for the next flush;
- 401/403 (the token, not the trial): nothing moves, the flush stops.

NaN sensor samples (one policy with the lab's eval ingest, ``finite_channels``): a channel that has a
non-finite sample is left out of the upload whole and named in ``info.dropped_channels``; the lab itself
refuses non-finite samples (422), so it never stores one and never drops anything silently.
"""
from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from fardp.records import TrialRecord

log = logging.getLogger(__name__)
PERMANENT = (400, 409, 413, 422)  # the lab looked at this trial and will never take it as it is
CREDENTIALS = (401, 403)


def finite_channels(record: TrialRecord) -> tuple[TrialRecord, list[str]]:
    """The record without channels that hold a NaN or infinite sample (or time), and their names;
    the names are added to ``info["dropped_channels"]``."""
    dropped = [name for name, tr in record.traces.items()
               if not (np.isfinite(tr.values).all() and np.isfinite(tr.t).all())]
    if not dropped:
        return record, []
    info = {**record.info, "dropped_channels": sorted(set(record.info.get("dropped_channels", [])) | set(dropped))}
    traces = {k: v for k, v in record.traces.items() if k not in dropped}
    return replace(record, traces=traces, info=info), dropped


@dataclass
class FlushResult:
    uploaded: list[str] = field(default_factory=list)  # uids stored now
    repeats: list[str] = field(default_factory=list)  # uids the lab already had
    pending: list[str] = field(default_factory=list)  # uids still waiting (lab unreachable, or credentials)
    rejected: list[tuple[str, str]] = field(default_factory=list)  # (uid, reason): moved to rejected/
    error: str | None = None


def _status(exc: Exception) -> int | None:
    return getattr(exc, "status", None)


class TrialQueue:
    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        self.pending_dir = self.folder / "pending"
        self.uploaded_dir = self.folder / "uploaded"
        self.rejected_dir = self.folder / "rejected"
        for d in (self.pending_dir, self.uploaded_dir, self.rejected_dir):
            d.mkdir(parents=True, exist_ok=True)

    def enqueue(self, record: TrialRecord) -> Path:
        return record.save(self.pending_dir)

    def pending(self) -> list[Path]:
        return sorted(self.pending_dir.glob("*.json"))

    def rejected(self) -> list[Path]:
        return sorted(p for p in self.rejected_dir.glob("*.json") if not p.name.endswith(".rejected.json"))

    def _move(self, path: Path, to: Path) -> None:
        # the json first: it is what makes a trial pending (an npz left behind by a crash is inert)
        for suffix in (".json", ".npz"):
            src = path.with_suffix(suffix)
            if src.exists():
                src.replace(to / src.name)

    def _reject(self, path: Path, uid: str, status: int | None, reason: str) -> None:
        note = {"uid": uid, "status": status, "reason": reason, "at": time.time()}
        (self.rejected_dir / (path.stem + ".rejected.json")).write_text(json.dumps(note, indent=1))
        self._move(path, self.rejected_dir)
        log.warning("lab refused trial %s for good (%s); moved to %s", uid, reason, self.rejected_dir)

    def flush(self, client, experiment_id: int | None = None, retries: int = 2, backoff_s: float = 0.5,
              sleep=time.sleep) -> FlushResult:
        """Upload every pending trial, oldest first. A trial the lab refuses for good goes to ``rejected/``
        and the others go on; a transient failure is retried ``retries`` times with backoff
        (``backoff_s``, doubling), after which it and the rest stay pending."""
        res = FlushResult()
        todo = self.pending()
        for i, path in enumerate(todo):
            try:
                rec = TrialRecord.load(path)
            except Exception as e:  # noqa: BLE001 - a damaged file can never be uploaded; keep it, aside
                self._reject(path, path.stem, None, f"unreadable trial file: {type(e).__name__}: {e}")
                res.rejected.append((path.stem, f"unreadable: {e}"))
                continue
            rec, dropped = finite_channels(rec)
            if dropped:
                log.warning("trial %s: channels with NaN/Inf samples left out: %s", rec.uid, ", ".join(dropped))
            delay = backoff_s
            for attempt in range(retries + 1):
                try:
                    out = client.upload_trial(rec, experiment_id=experiment_id)
                    error = None
                    break
                except ValueError as e:  # not even JSON (a NaN in info): no lab will ever take it
                    error, status = f"{type(e).__name__}: {e}", 422
                    break
                except Exception as e:  # noqa: BLE001 - offline, 5xx, refused, timed out: tell them apart
                    error, status = f"{type(e).__name__}: {e}", _status(e)
                    if status in PERMANENT or status in CREDENTIALS or attempt == retries:
                        break
                    sleep(delay)
                    delay *= 2
            if error is None:
                (res.uploaded if out.get("created") else res.repeats).append(rec.uid)
                self._move(path, self.uploaded_dir)
            elif status in PERMANENT:
                self._reject(path, rec.uid, status, error)
                res.rejected.append((rec.uid, error))
            else:  # the lab is away, or our token is not accepted: keep this one and the rest
                res.error = error
                res.pending += [rec.uid] + [p.stem for p in todo[i + 1:]]
                log.warning("lab upload failed, %d trial(s) stay queued in %s: %s", len(todo) - i,
                            self.pending_dir, res.error)
                return res
        return res
