"""``fardp-lab up`` on a fresh data directory: migrations, first admin token, API + worker + viewer
answering, and Ctrl-C (SIGINT) stopping every child."""
from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

ROOT = Path(__file__).resolve().parents[2]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _children_of(pid: int) -> list[int]:
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True).stdout
    return [int(x) for x in out.split()]


@pytest.mark.slow
def test_lab_up_starts_everything_and_stops_on_ctrl_c(tmp_path):
    api, viewer = _free_port(), _free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("FARDP_")}
    env.update(PYTHONPATH=str(ROOT), FARDP_API_PORT=str(api), FARDP_VIEWER_PORT=str(viewer))
    log = open(tmp_path / "up.log", "w+")
    proc = subprocess.Popen([sys.executable, "-m", "backend.cli", "up", "--data-dir", str(tmp_path / "lab")],
                            cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT)
    try:
        token = None
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            m = re.search(r"admin token .*: (fardp_\S+)", Path(log.name).read_text())
            if m:
                token = m.group(1)
                try:
                    r = httpx.get(f"http://127.0.0.1:{api}/api/v1/me", headers={"Authorization": f"Bearer {token}"})
                    if r.status_code == 200:
                        break
                except httpx.HTTPError:
                    pass
            time.sleep(0.3)
        else:
            raise AssertionError(Path(log.name).read_text())
        assert r.json()["role"] == "admin"
        assert (tmp_path / "lab" / "lab.sqlite").exists() and (tmp_path / "lab" / "broker.sqlite").exists()
        for _ in range(100):
            try:
                if httpx.get(f"http://127.0.0.1:{viewer}/").status_code == 200:
                    break
            except httpx.HTTPError:
                time.sleep(0.3)
        else:
            raise AssertionError("viewer did not answer")
        children = _children_of(proc.pid)
        assert len(children) == 3, children
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(40)
    assert proc.returncode == 0, Path(log.name).read_text()[-3000:]
    for pid in children:
        assert not Path(f"/proc/{pid}").exists() or "Z" in Path(f"/proc/{pid}/stat").read_text().split()[2]
    # a second start finds the admin and prints no new token
    out = subprocess.run([sys.executable, "-m", "backend.cli", "migrate", "--data-dir", str(tmp_path / "lab")],
                         cwd=ROOT, env=env, capture_output=True, text=True)
    assert out.returncode == 0 and "admin token" not in out.stdout
