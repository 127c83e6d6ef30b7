"""Issue 23, point 14: ``fardp-lab up`` keeps the lab up. A child that dies is restarted with backoff and
the restart is logged; the others are not touched; only a child that keeps dying stops the lab."""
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

from backend.supervisor import Supervisor

ROOT = Path(__file__).resolve().parents[2]
SLEEPER = [sys.executable, "-c", "import time; time.sleep(120)"]
CRASHER = [sys.executable, "-c", "raise SystemExit(3)"]


def _until(cond, timeout=20.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.05)
    return False


def test_a_dead_child_is_restarted_with_backoff_and_the_others_keep_running():
    logs = []
    sup = Supervisor({"api": SLEEPER, "worker": SLEEPER}, backoff_s=0.2, log=logs.append)
    sup.start()
    try:
        before = sup.pids()
        os.kill(before["worker"], signal.SIGKILL)
        t0 = time.monotonic()
        assert _until(lambda: sup.poll() and sup.pids().get("worker") not in (None, before["worker"]))
        assert time.monotonic() - t0 >= 0.2  # it waited for the backoff
        assert sup.pids()["api"] == before["api"]  # the API was not touched
        assert any("worker exited with -9; restarting it in 0.2 s" in m for m in logs), logs
        assert any(re.search(r"worker restarted \(pid \d+\)", m) for m in logs), logs
        # the second death in the window waits twice as long
        os.kill(sup.pids()["worker"], signal.SIGKILL)
        assert _until(lambda: not sup.poll() or "restarting it in 0.4 s" in " ".join(logs))
    finally:
        sup.stop(grace_s=5)
    assert not sup.pids()


def test_a_child_that_keeps_dying_stops_the_lab():
    logs = []
    sup = Supervisor({"api": SLEEPER, "viewer": CRASHER}, backoff_s=0.01, max_restarts=3, window_s=60,
                     log=logs.append)
    sup.start()
    try:
        assert _until(lambda: not sup.poll(), timeout=30)
        assert sup.failed == "viewer" and "stopping the lab" in logs[-1]
        assert sum("viewer restarted" in m for m in logs) == 3
    finally:
        sup.stop(grace_s=5)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _children_of(pid: int) -> dict[int, str]:
    out = subprocess.run(["ps", "-o", "pid=,args=", "--ppid", str(pid)], capture_output=True, text=True).stdout
    return {int(line.split(None, 1)[0]): line.split(None, 1)[1] for line in out.strip().splitlines()}


@pytest.mark.slow
def test_lab_up_restarts_a_sigkilled_worker_and_the_api_stays_up(tmp_path):
    api = _free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("FARDP_")}
    env.update(PYTHONPATH=str(ROOT), FARDP_API_PORT=str(api), FARDP_VIEWER_PORT=str(_free_port()))
    log = open(tmp_path / "up.log", "w+")
    proc = subprocess.Popen([sys.executable, "-m", "backend.cli", "up", "--data-dir", str(tmp_path / "lab")],
                            cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT)
    text = lambda: Path(log.name).read_text()  # noqa: E731
    try:
        assert _until(lambda: "admin token" in text(), 90), text()
        token = re.search(r"admin token .*: (fardp_\S+)", text()).group(1)

        def api_ok():
            try:
                return httpx.get(f"http://127.0.0.1:{api}/api/v1/me", headers={"Authorization": f"Bearer {token}"},
                                 timeout=5).status_code == 200
            except httpx.HTTPError:
                return False

        assert _until(api_ok, 90), text()
        worker = next(pid for pid, args in _children_of(proc.pid).items() if "celery" in args)
        os.kill(worker, signal.SIGKILL)
        assert _until(lambda: "worker restarted" in text(), 30), text()
        new = [pid for pid, args in _children_of(proc.pid).items() if "celery" in args]
        assert new and worker not in new
        assert proc.poll() is None and api_ok()  # the lab is still up, the API still answers
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(60)
    assert proc.returncode == 0, text()[-3000:]
