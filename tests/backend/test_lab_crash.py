"""What already held before issue 23 and must keep holding: trials uploaded while the API process is
SIGKILLed (twice) and restarted are all stored, none twice. The uploader is the robot's: it retries the
same trial (same uid) until the lab answers."""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
N_TRIALS = 60


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Api:
    def __init__(self, env: dict, port: int, log: Path):
        self.env, self.port, self.log = env, port, open(log, "ab")
        self.proc = None

    def start(self):
        self.proc = subprocess.Popen([sys.executable, "-m", "uvicorn", "backend.asgi:app", "--port", str(self.port),
                                      "--log-level", "warning"], cwd=ROOT, env=self.env, stdout=self.log,
                                     stderr=subprocess.STDOUT)
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            try:
                if httpx.get(f"http://127.0.0.1:{self.port}/api/v1/health", timeout=2).status_code == 200:
                    return
            except httpx.HTTPError:
                time.sleep(0.2)
        raise AssertionError("API did not start")

    def kill(self):
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(10)


@pytest.mark.slow
def test_uploads_through_two_api_kills_lose_and_duplicate_nothing(db_url, tmp_path):
    from backend.cli import prepare
    from backend.settings import Settings
    from fardp.records import Trace, TrialRecord
    from fardp.tracking import Client

    env = {k: v for k, v in os.environ.items() if not k.startswith("FARDP_")}
    env.update(PYTHONPATH=str(ROOT), FARDP_DATA_DIR=str(tmp_path / "lab"), FARDP_DATABASE_URL=db_url)
    token = prepare(Settings(data_dir=tmp_path / "lab", database_url=db_url))
    if token is None:  # the PostgreSQL schema already has an admin (the fixture empties tables, so not here)
        pytest.skip("no fresh admin token")
    api = Api(env, _free_port(), tmp_path / "api.log")
    api.start()
    client = Client(f"http://127.0.0.1:{api.port}", token, timeout=10, retries=0)
    t = np.arange(90) / 30.0
    records = [TrialRecord(task="dual_button_press", method="fardp", outcome="success", source="real",
                           uid=f"crash{i:07d}", traces={"fz": Trace(t, np.sin(t + i))}) for i in range(N_TRIALS)]
    done, errors = [], []

    def upload_all():
        for rec in records:
            deadline = time.monotonic() + 120
            while True:
                try:
                    client.upload_trial(rec)
                    done.append(rec.uid)
                    break
                except Exception as e:  # noqa: BLE001 - the API is down: the robot tries again
                    if time.monotonic() > deadline:
                        errors.append(f"{rec.uid}: {e}")
                        return
                    time.sleep(0.2)

    uploader = threading.Thread(target=upload_all)
    uploader.start()
    for at in (N_TRIALS // 3, 2 * N_TRIALS // 3):
        while len(done) < at and uploader.is_alive():
            time.sleep(0.01)
        api.kill()  # mid-stream: a request may be in flight
        api.start()
    uploader.join(300)
    try:
        assert not errors and len(done) == N_TRIALS, errors
        page = httpx.get(f"http://127.0.0.1:{api.port}/api/v1/trials", params={"limit": 500},
                         headers={"Authorization": f"Bearer {token}"}).json()
        uids = [row["uid"] for row in page["items"]]
        assert page["total"] == N_TRIALS and sorted(uids) == sorted(r.uid for r in records)  # 0 lost, 0 twice
    finally:
        api.kill()
