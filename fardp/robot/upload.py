"""The on-disk upload queue of deployed trials: every trial is saved to ``pending/`` first, uploaded
when the lab answers, then moved to ``uploaded/``. The lab deduplicates on the trial's ``uid``, so a
trial whose upload succeeded but whose move did not (a crash, a lost response) is simply sent again
and comes back as a repeat; nothing is ever stored twice, and an offline robot loses nothing."""
from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

from fardp.eval.records import TrialRecord

log = logging.getLogger(__name__)


@dataclass
class FlushResult:
    uploaded: list[str] = field(default_factory=list)  # uids stored now
    repeats: list[str] = field(default_factory=list)  # uids the lab already had
    pending: list[str] = field(default_factory=list)  # uids still waiting (lab unreachable or refused)
    error: str | None = None


class TrialQueue:
    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        self.pending_dir = self.folder / "pending"
        self.uploaded_dir = self.folder / "uploaded"
        self.pending_dir.mkdir(parents=True, exist_ok=True)
        self.uploaded_dir.mkdir(parents=True, exist_ok=True)

    def enqueue(self, record: TrialRecord) -> Path:
        return record.save(self.pending_dir)

    def pending(self) -> list[Path]:
        return sorted(self.pending_dir.glob("*.json"))

    def flush(self, client, experiment_id: int | None = None) -> FlushResult:
        """Upload every pending trial, oldest first; stops at the first failure (the rest keep waiting)."""
        res = FlushResult()
        todo = self.pending()
        for i, path in enumerate(todo):
            rec = TrialRecord.load(path)
            try:
                out = client.upload_trial(rec, experiment_id=experiment_id)
            except Exception as e:  # noqa: BLE001 - offline, refused, timed out: keep it queued
                res.error = f"{type(e).__name__}: {e}"
                res.pending += [TrialRecord.load(p).uid for p in todo[i:]]
                log.warning("lab upload failed, %d trial(s) stay queued in %s: %s", len(todo) - i,
                            self.pending_dir, res.error)
                return res
            (res.uploaded if out.get("created") else res.repeats).append(rec.uid)
            # the json first: it is what makes a trial pending, and this one is stored now
            for suffix in (".json", ".npz"):
                src = path.with_suffix(suffix)
                src.replace(self.uploaded_dir / src.name)
        return res
