"""Memory of a large trial export: the API's peak resident memory while it sends a ~185 MB CSV.

    python benchmarks/export_memory.py [--trials 3000] [--info-kb 60] [--format csv]

A SQLite lab database gets ``--trials`` trials with ``--info-kb`` KB of ``info`` each, written straight into
the database; the API runs as a real uvicorn process, and this process downloads ``GET /trials/export``,
discarding the bytes as they arrive. Prints one JSON line:

- ``export_bytes``, ``export_s``: the size of the download and its wall time;
- ``rss_before_mb``: the API's resident memory just before the export (after a small warm-up export);
- ``peak_rss_growth_mb``: the API's peak resident memory during the export (Linux ``VmHWM``, which the warm-up
  reset counts from) minus ``rss_before_mb``.

Target: ``peak_rss_growth_mb`` < 50 for 3,000 trials of 60 KB (an export built in memory grew by about 600 MB).
"""
from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from fardp.vocabulary.tasks import BUTTON_PRESS  # noqa: E402


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _seed(url: str, trials: int, info_kb: int) -> str:
    """The trials, and a viewer token to export them with."""
    from sqlalchemy import insert

    from backend.auth import service
    from backend.db import make_engine, make_session_factory, utcnow
    from backend.trials.models import Trial

    engine = make_engine(url)
    for start in range(0, trials, 250):  # batches keep this process's own memory small
        rows = [dict(uid=f"export{i:08d}", task=BUTTON_PRESS, method="fardp", source="sim",
                     outcome="success", eff_outcome="success", duration_s=10.0, annotation_count=0,
                     info={"log": uuid.uuid4().hex * (info_kb * 1024 // 32)}, config={}, created_at=utcnow())
                for i in range(start, min(start + 250, trials))]
        with engine.begin() as conn:
            conn.execute(insert(Trial), rows)
    with make_session_factory(engine)() as s:
        token = service.issue_token(s, service.create_user(s, "exporter", "viewer"))[1]
        s.commit()
    engine.dispose()
    return token


def _kb(pid: int, field: str) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    raise KeyError(field)


def _reset_peak(pid: int) -> None:
    """Linux: writing 5 to clear_refs resets VmHWM to the current RSS."""
    Path(f"/proc/{pid}/clear_refs").write_text("5")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=3000)
    ap.add_argument("--info-kb", type=int, default=60)
    ap.add_argument("--format", choices=("csv", "json"), default="csv")
    args = ap.parse_args()
    from backend.migrate import upgrade

    with tempfile.TemporaryDirectory() as tmp:
        url = f"sqlite:///{tmp}/lab.sqlite"
        upgrade(url)
        token = _seed(url, args.trials, args.info_kb)
        port = _free_port()
        env = {**os.environ, "PYTHONPATH": str(ROOT), "FARDP_DATABASE_URL": url, "FARDP_DATA_DIR": tmp,
               "FARDP_REAPER_INTERVAL_S": "3600"}
        server = subprocess.Popen([sys.executable, "-m", "uvicorn", "backend.asgi:app", "--port", str(port),
                                   "--log-level", "warning", "--no-access-log"], env=env, cwd=ROOT)
        try:
            with httpx.Client(base_url=f"http://127.0.0.1:{port}/api/v1", timeout=600,
                              headers={"Authorization": f"Bearer {token}"}) as http:
                for _ in range(300):
                    try:
                        if http.get("/health").status_code == 200:
                            break
                    except httpx.HTTPError:
                        time.sleep(0.1)
                http.get("/trials/export", params={"format": args.format, "method": "dp"}).raise_for_status()
                time.sleep(0.5)
                _reset_peak(server.pid)
                before = _kb(server.pid, "VmRSS")
                size, t0 = 0, time.perf_counter()
                with http.stream("GET", "/trials/export", params={"format": args.format}) as r:
                    r.raise_for_status()
                    for chunk in r.iter_raw():
                        size += len(chunk)
                seconds = time.perf_counter() - t0
                peak = _kb(server.pid, "VmHWM")
        finally:
            server.terminate()
            server.wait(20)
    print(json.dumps({"trials": args.trials, "info_kb": args.info_kb, "format": args.format,
                      "export_bytes": size, "export_s": round(seconds, 2), "rss_before_mb": round(before / 1024, 1),
                      "peak_rss_growth_mb": round((peak - before) / 1024, 1)}))


if __name__ == "__main__":
    main()
