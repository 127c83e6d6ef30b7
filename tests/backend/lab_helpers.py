"""Shared helpers: an API client with tokens for each role, and trial payload builders."""
from __future__ import annotations

import base64
import uuid

import numpy as np
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.auth import service as auth
from backend.jobs.dispatch import NullDispatcher
from backend.settings import Settings


class Lab:
    """An in-process API with an admin, an annotator and a viewer token."""

    def __init__(self, db_url: str, data_dir, **settings):
        self.settings = Settings(data_dir=data_dir, database_url=db_url, **settings)
        self.dispatcher = NullDispatcher()
        self.app = create_app(self.settings, dispatcher=self.dispatcher, run_reaper=False)
        self.client = TestClient(self.app)
        self.tokens = {}
        with self.app.state.session_factory() as s:
            for role in ("admin", "annotator", "viewer"):
                user = auth.create_user(s, f"{role}-user", role)
                self.tokens[role] = auth.issue_token(s, user)[1]
            s.commit()

    def h(self, role: str = "admin") -> dict:
        return {"Authorization": f"Bearer {self.tokens[role]}"}

    def get(self, path, role="viewer", **kw):
        return self.client.get("/api/v1" + path, headers=self.h(role), **kw)

    def post(self, path, json=None, role="annotator", **kw):
        # json.dumps (not httpx's strict encoder) so that tests can send NaN/Infinity literals
        import json as _json

        return self.client.post("/api/v1" + path, content=_json.dumps(json),
                                headers={**self.h(role), "content-type": "application/json"}, **kw)


def b64(arr, dtype="<f8") -> str:
    return base64.b64encode(np.asarray(arr, dtype=dtype).tobytes()).decode()


def trace(channel: str, n: int = 900, rate: float | None = 30.0, seed: int = 0, dtype: str = "f8") -> dict:
    rng = np.random.default_rng(seed)
    values = rng.normal(size=n)
    d = {"channel": channel, "dtype": dtype, "values": b64(values, "<" + dtype)}
    if rate:
        d["rate_hz"] = rate
    else:
        d["t"] = b64(np.arange(n) / 30.0)
    return d


def trial(task="dual_button_press", method="fardp", outcome="success", source="sim", channels=2, n=90,
          **kw) -> dict:
    d = {"uid": uuid.uuid4().hex, "task": task, "method": method, "outcome": outcome, "source": source,
         "traces": [trace(f"ch{i}", n, seed=i) for i in range(channels)]}
    if outcome == "failure":
        d["failure_category"] = "timeout"
    d.update(kw)
    return d
