"""Trace ingest / read / results-summary latency through the HTTP API, on SQLite and PostgreSQL.

    python benchmarks/trace_ingest.py [--postgres URL]

PostgreSQL runs when ``--postgres`` or ``FARDP_TEST_POSTGRES_URL`` is given (in a throw-away
schema). The API runs as a real uvicorn process; this process is the client (httpx, keep-alive).
Prints one JSON line:

- ``ingest_points_per_s``: 20 trials x 20 channels x 900 samples uploaded one trial per request
  (base64 little-endian float64 values at a fixed rate), samples per second of wall time, median of
  3 rounds (``_best``: the fastest round);
- ``read_one_channel_ms_median``: GET of one 900-sample channel (JSON), median of 200;
- ``summary_ms_median``: GET /results/summary over 10,000 stored trials (3 methods x 3 tasks,
  some annotated), median of 30.

Targets: >= 1,000,000 points/s ingest on SQLite, <= 5 ms read, <= 100 ms summary.
"""
from __future__ import annotations

import argparse
import base64
import json
import os
import random
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import httpx
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from fardp.vocabulary.tasks import BUTTON_PRESS, TASK_NAMES  # noqa: E402

TRIALS, CHANNELS, SAMPLES = 20, 20, 900
ROUNDS = 3  # ingest rounds; the median is reported
SUMMARY_TRIALS = 10_000


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _payloads() -> list[dict]:
    rng = np.random.default_rng(0)
    out = []
    for _ in range(TRIALS):
        traces = [{"channel": f"ch{c:02d}", "dtype": "f8", "rate_hz": 30.0,
                   "values": base64.b64encode(rng.normal(size=SAMPLES).astype("<f8").tobytes()).decode()}
                  for c in range(CHANNELS)]
        out.append({"uid": uuid.uuid4().hex, "task": BUTTON_PRESS, "method": "fardp",
                    "outcome": "success", "source": "real", "lane": "left", "traces": traces})
    return out


def _seed_trials(url: str) -> None:
    """10,000 trials straight into the database (the summary, not the ingest, is measured here)."""
    from sqlalchemy import insert

    from backend.db import make_engine, utcnow
    from backend.trials.models import Trial

    rnd = random.Random(0)
    lanes = ["right", "middle_right", "middle_left", "left", None]
    rows = []
    for i in range(SUMMARY_TRIALS):
        outcome = "success" if rnd.random() < 0.7 else "failure"
        annotated = rnd.random() < 0.2
        rows.append(dict(uid=f"bench{i:08d}", task=rnd.choice(TASK_NAMES),
                         method=rnd.choice(["fardp", "dp", "rdp"]), source=rnd.choice(["sim", "real"]),
                         outcome=outcome, failure_category=None if outcome == "success" else "timeout",
                         lane=rnd.choice(lanes), duration_s=10.0, info={}, config={},
                         eff_outcome=outcome if not annotated else rnd.choice(["success", "failure"]),
                         eff_failure_category=None, eff_lane=rnd.choice(lanes), annotation_count=int(annotated),
                         created_at=utcnow()))
    engine = make_engine(url)
    with engine.begin() as conn:
        conn.execute(insert(Trial), rows)
    engine.dispose()


def _admin_token(url: str) -> str:
    from backend.auth import service
    from backend.db import make_engine, make_session_factory

    engine = make_engine(url)
    with make_session_factory(engine)() as s:
        user = service.create_user(s, f"bench-{uuid.uuid4().hex[:6]}", "admin")
        token = service.issue_token(s, user)[1]
        s.commit()
    engine.dispose()
    return token


def run_backend(db_url: str, data_dir: Path) -> dict:
    from backend.migrate import upgrade

    upgrade(db_url)
    token = _admin_token(db_url)
    port = _free_port()
    env = {**os.environ, "PYTHONPATH": str(ROOT), "FARDP_DATABASE_URL": db_url, "FARDP_DATA_DIR": str(data_dir),
           "FARDP_REAPER_INTERVAL_S": "3600"}
    server = subprocess.Popen([sys.executable, "-m", "uvicorn", "backend.asgi:app", "--port", str(port),
                               "--log-level", "warning", "--no-access-log"], env=env, cwd=ROOT)
    base = f"http://127.0.0.1:{port}/api/v1"
    headers = {"Authorization": f"Bearer {token}", "content-type": "application/json"}
    try:
        with httpx.Client(base_url=base, headers=headers, timeout=60) as http:
            for _ in range(200):
                try:
                    if http.get("/health").status_code == 200:
                        break
                except httpx.HTTPError:
                    time.sleep(0.1)
            http.post("/trials", content=json.dumps(_payloads()[0]).encode())  # warm-up (imports, caches)
            rounds, ids = [], []
            for _ in range(ROUNDS):  # fresh uids each round; a shared machine makes single rounds noisy
                bodies = [json.dumps(p).encode() for p in _payloads()]
                t0 = time.perf_counter()
                for body in bodies:
                    r = http.post("/trials", content=body)
                    r.raise_for_status()
                    ids.append(r.json()["trial"]["id"])
                rounds.append(time.perf_counter() - t0)
            ingest_s = statistics.median(rounds)
            reads = []
            for i in range(220):
                t = time.perf_counter()
                r = http.get(f"/trials/{ids[i % len(ids)]}/traces/ch{i % CHANNELS:02d}")
                reads.append(time.perf_counter() - t)
                assert r.status_code == 200 and len(r.json()["values"]) == SAMPLES
            _seed_trials(db_url)
            summaries = []
            for _ in range(33):
                t = time.perf_counter()
                r = http.get("/results/summary")
                summaries.append(time.perf_counter() - t)
                r.raise_for_status()
            assert r.json()["trials"] >= SUMMARY_TRIALS
    finally:
        server.terminate()
        server.wait(10)
    points = TRIALS * CHANNELS * SAMPLES
    return {"ingest_points_per_s": round(points / ingest_s), "ingest_s": round(ingest_s, 4),
            "ingest_points_per_s_best": round(points / min(rounds)),
            "read_one_channel_ms_median": round(statistics.median(reads[20:]) * 1000, 3),
            "summary_ms_median": round(statistics.median(summaries[3:]) * 1000, 2)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--postgres", default=os.environ.get("FARDP_TEST_POSTGRES_URL"))
    args = parser.parse_args()
    out = {"benchmark": "trace_ingest", "trials": TRIALS, "channels": CHANNELS, "samples": SAMPLES,
           "summary_trials": SUMMARY_TRIALS, "cpus": os.cpu_count(),
           "load_avg_1m_before": round(os.getloadavg()[0], 2)}  # the latencies scale with a busy machine
    with tempfile.TemporaryDirectory() as tmp:
        out["sqlite"] = run_backend(f"sqlite:///{tmp}/bench.sqlite", Path(tmp))
        if args.postgres:
            from sqlalchemy import text

            from backend.db import make_engine

            schema = f"fardp_bench_{uuid.uuid4().hex[:8]}"
            eng = make_engine(args.postgres)
            with eng.begin() as c:
                c.execute(text(f'CREATE SCHEMA "{schema}"'))
            sep = "&" if "?" in args.postgres else "?"
            try:
                out["postgres"] = run_backend(f"{args.postgres}{sep}options=-csearch_path%3D{schema}", Path(tmp))
            finally:
                with eng.begin() as c:
                    c.execute(text(f'DROP SCHEMA "{schema}" CASCADE'))
                eng.dispose()
        else:
            out["postgres"] = None
    s = out["sqlite"]
    out["targets_met"] = (s["ingest_points_per_s"] >= 1_000_000 and s["read_one_channel_ms_median"] <= 5
                          and s["summary_ms_median"] <= 100)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
