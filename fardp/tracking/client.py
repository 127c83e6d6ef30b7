"""Python client of the lab API, for the real robot's trial recorder and for scripts.

Standard library only (``fardp`` has no web dependencies). Uploads are idempotent on the trial's
``uid``, so a retry after a timeout or a dropped connection never stores a trial twice::

    from fardp.tracking import Client
    lab = Client("http://lab:8765", token)
    lab.upload_trial(record)              # a fardp.records.TrialRecord with its traces
    lab.upload_folder("runs/robot/2026-12-13")
"""
from __future__ import annotations

import base64
import json
import time
import urllib.error
import urllib.parse
import urllib.request
from pathlib import Path

import numpy as np

from fardp.records import TrialRecord, _default, load_trials

RETRY_STATUS = (502, 503, 504)


class ClientError(Exception):
    def __init__(self, status: int, message: str):
        super().__init__(f"HTTP {status}: {message}")
        self.status = status
        self.message = message


def _b64(arr: np.ndarray, dtype: str) -> str:
    return base64.b64encode(np.ascontiguousarray(arr, dtype=dtype).tobytes()).decode()


def trial_payload(record: TrialRecord, experiment_id: int | None = None, job_id: int | None = None,
                  values_dtype: str = "f8") -> dict:
    """The JSON body for ``POST /api/v1/trials``: metadata plus packed little-endian traces."""
    meta = json.loads(json.dumps(record.meta(), default=_default))
    traces = [{"channel": name, "dtype": values_dtype, "values": _b64(tr.values, "<" + values_dtype),
               "t": _b64(tr.t, "<f8")} for name, tr in record.traces.items()]
    return {**meta, "experiment_id": experiment_id, "job_id": job_id, "traces": traces}


class Client:
    def __init__(self, url: str, token: str, timeout: float = 30.0, retries: int = 4):
        self.base = url.rstrip("/") + "/api/v1"
        self.token = token
        self.timeout = timeout
        self.retries = retries

    # ---- transport ----------------------------------------------------------------------------
    def request(self, method: str, path: str, body=None, params: dict | None = None):
        query = {k: v for k, v in (params or {}).items() if v is not None}
        url = self.base + path + ("?" + urllib.parse.urlencode(query, doseq=True) if query else "")
        data = None if body is None else json.dumps(body, allow_nan=False).encode()
        headers = {"Authorization": f"Bearer {self.token}", "Accept": "application/json"}
        if data is not None:
            headers["Content-Type"] = "application/json"
        for attempt in range(self.retries + 1):
            req = urllib.request.Request(url, data=data, headers=headers, method=method)
            try:
                with urllib.request.urlopen(req, timeout=self.timeout) as resp:
                    raw = resp.read()
                    return json.loads(raw) if raw else None
            except urllib.error.HTTPError as e:
                detail = e.read().decode(errors="replace")
                try:
                    detail = json.loads(detail).get("detail", detail)
                except (ValueError, AttributeError):
                    pass
                if e.code not in RETRY_STATUS or attempt == self.retries:
                    raise ClientError(e.code, str(detail)) from None
            except (urllib.error.URLError, ConnectionError, TimeoutError):
                if attempt == self.retries:
                    raise
            time.sleep(min(0.5 * 2 ** attempt, 8.0))  # safe to repeat: uploads are idempotent on uid

    # ---- trials -------------------------------------------------------------------------------
    def upload_trial(self, record: TrialRecord, experiment_id: int | None = None, job_id: int | None = None,
                     values_dtype: str = "f8") -> dict:
        """Returns ``{"trial": {...}, "created": bool}`` (``created`` is false for a repeat)."""
        return self.request("POST", "/trials", trial_payload(record, experiment_id, job_id, values_dtype))

    def upload_trials(self, records: list[TrialRecord], experiment_id: int | None = None,
                      batch: int = 50) -> list[int]:
        """Bulk upload in batches (each batch is stored entirely or not at all); returns trial ids."""
        ids: list[int] = []
        for i in range(0, len(records), batch):
            body = {"trials": [trial_payload(r, experiment_id) for r in records[i:i + batch]]}
            ids += self.request("POST", "/trials/bulk", body)["ids"]
        return ids

    def upload_folder(self, folder: str | Path, experiment_id: int | None = None) -> list[int]:
        return self.upload_trials(load_trials(folder), experiment_id)

    def trial(self, trial_id: int) -> dict:
        return self.request("GET", f"/trials/{trial_id}")

    def trial_by_uid(self, uid: str) -> dict:
        return self.request("GET", f"/trials/by-uid/{uid}")

    def trials(self, **filters) -> dict:
        return self.request("GET", "/trials", params=filters)

    def trace(self, trial_id: int, channel: str, points: int = 1000, raw: bool = False) -> tuple[np.ndarray, np.ndarray]:
        d = self.request("GET", f"/trials/{trial_id}/traces/{urllib.parse.quote(channel)}",
                         params={"points": points, "raw": str(raw).lower(), "encoding": "base64"})
        return (np.frombuffer(base64.b64decode(d["t"]), "<f8"), np.frombuffer(base64.b64decode(d["values"]), "<f8"))

    def annotate(self, trial_id: int, outcome: str, failure_category: str | None = None, lane: str | None = None,
                 note: str = "", confirm_override: bool = False) -> dict:
        """``confirm_override``: give a simulator-judged trial (sim, rehearsal) another outcome than its verdict."""
        return self.request("POST", f"/trials/{trial_id}/annotations",
                            {"outcome": outcome, "failure_category": failure_category, "lane": lane, "note": note,
                             "confirm_override": confirm_override})

    # ---- jobs, experiments, results -----------------------------------------------------------
    def create_experiment(self, name: str, description: str = "") -> dict:
        return self.request("POST", "/experiments", {"name": name, "description": description})

    def create_job(self, task: str, method: str = "fardp", preset: str = "tiny", overrides=(), stages=None,
                   seed: int = 0, experiment_id: int | None = None) -> dict:
        body = {"task": task, "method": method, "preset": preset, "overrides": list(overrides), "seed": seed,
                "experiment_id": experiment_id}
        if stages is not None:
            body["stages"] = list(stages)
        return self.request("POST", "/jobs", body)

    def job(self, job_id: int) -> dict:
        return self.request("GET", f"/jobs/{job_id}")

    def cancel_job(self, job_id: int) -> dict:
        return self.request("POST", f"/jobs/{job_id}/cancel")

    def retry_job(self, job_id: int) -> dict:
        return self.request("POST", f"/jobs/{job_id}/retry")

    def results(self, **filters) -> dict:
        return self.request("GET", "/results/summary", params=filters)
