"""``fardp-lab up``'s process supervisor: the API, the worker and the viewer run as children; one that dies
is started again after a backoff (1 s, doubling up to 30 s), and the restart is logged. Only a child that
keeps dying (``max_restarts`` times within ``window_s``) stops the lab, with exit status 1. A child that
stayed up for ``window_s`` has its count forgotten.

On Ctrl-C / SIGTERM every child gets SIGTERM (Celery's main process then does its warm shutdown), and
whatever is still running after the grace period is SIGKILLed with its whole process group.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections import deque
from dataclasses import dataclass, field


@dataclass
class Child:
    name: str
    cmd: list[str]
    proc: subprocess.Popen | None = None
    restarts: deque = field(default_factory=deque)  # monotonic times of recent restarts
    restart_at: float | None = None  # when a dead child is due to start again


class Supervisor:
    def __init__(self, cmds: dict[str, list[str]], backoff_s: float = 1.0, max_backoff_s: float = 30.0,
                 max_restarts: int = 5, window_s: float = 120.0, log=None, env: dict | None = None):
        self.children = {name: Child(name, cmd) for name, cmd in cmds.items()}
        self.backoff_s, self.max_backoff_s = backoff_s, max_backoff_s
        self.max_restarts, self.window_s = max_restarts, window_s
        self.env = env
        self.log = log or (lambda msg: print(f"fardp lab: {msg}", file=sys.stderr, flush=True))
        self.failed: str | None = None

    def _spawn(self, child: Child) -> None:
        # own process group: we stop the children, not the terminal's Ctrl-C
        child.proc = subprocess.Popen(child.cmd, start_new_session=True, env=self.env)
        child.restart_at = None

    def start(self) -> None:
        for child in self.children.values():
            self._spawn(child)

    def pids(self) -> dict[str, int]:
        return {c.name: c.proc.pid for c in self.children.values() if c.proc is not None and c.proc.poll() is None}

    def poll(self, now: float | None = None) -> bool:
        """One supervision step; False once a child has failed too often (the lab should stop)."""
        now = time.monotonic() if now is None else now
        for child in self.children.values():
            if child.restart_at is not None:
                if now >= child.restart_at:
                    self._spawn(child)
                    self.log(f"{child.name} restarted (pid {child.proc.pid})")
                continue
            code = child.proc.poll()
            if code is None:
                continue
            while child.restarts and now - child.restarts[0] > self.window_s:
                child.restarts.popleft()
            if len(child.restarts) >= self.max_restarts:
                self.failed = child.name
                self.log(f"{child.name} exited with {code}, its {len(child.restarts) + 1}th exit within "
                         f"{self.window_s:.0f} s; stopping the lab")
                return False
            child.restarts.append(now)
            delay = min(self.backoff_s * 2 ** (len(child.restarts) - 1), self.max_backoff_s)
            child.restart_at = now + delay
            self.log(f"{child.name} exited with {code}; restarting it in {delay:.1f} s "
                     f"(restart {len(child.restarts)} of at most {self.max_restarts} within {self.window_s:.0f} s)")
        return True

    def stop(self, grace_s: float = 15.0) -> None:
        procs = [c.proc for c in self.children.values() if c.proc is not None]
        for p in procs:
            if p.poll() is None:
                # the main process only: Celery's main process shuts its pool children down itself
                p.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + grace_s
        for p in procs:
            try:
                p.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(p.pid, signal.SIGKILL)  # the whole group, pool children included
                except ProcessLookupError:
                    pass
                p.wait()
