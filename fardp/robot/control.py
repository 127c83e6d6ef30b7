"""The 100 Hz command layer on a real clock: its own thread, calling the very
:class:`fardp.control.command_layer.CommandLayer` the simulator uses (interpolation between policy
targets, p_cmd = p_policy - lambda f_ext), with the safety checks in front of every command.

Ticks are scheduled on absolute deadlines (t0 + k / rate), so a late tick does not shift all later
ones; a tick more than a full period late is skipped rather than sent in a burst (``overruns``).
"""
from __future__ import annotations

import threading
import time
from typing import Callable

import numpy as np

from fardp.control.command_layer import CommandLayer
from fardp.robot.base import Robot, now
from fardp.robot.safety import SafetyMonitor

TickHook = Callable[..., None]  # (t_tick, state, cmd, policy_target, frames) -> None


class CommandThread:
    def __init__(self, robot: Robot, layer: CommandLayer, safety: SafetyMonitor, t0: float,
                 compensate: bool = True, on_tick: TickHook | None = None, frame_times: Callable | None = None):
        self.robot, self.layer, self.safety, self.t0 = robot, layer, safety, t0
        self.compensate = compensate
        self.on_tick = on_tick
        self.frame_times = frame_times  # () -> {camera: newest frame time} for the camera watchdog
        self.period = 1.0 / layer.rate_hz
        self._lock = threading.Lock()  # the policy thread sets targets while this thread reads them
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="command-100hz", daemon=True)
        self.abort_reason: str | None = None
        self.tick_times: list[float] = []  # host time of each sent command
        self.overruns = 0

    def set_target(self, target: np.ndarray, hold: float) -> None:
        with self._lock:
            self.layer.set_target(now() - self.t0, target, hold)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(2.0)

    @property
    def running(self) -> bool:
        return self._thread.is_alive()

    def _abort(self, reason: str) -> None:
        self.abort_reason = reason
        try:
            self.robot.emergency_stop()
        finally:
            self._stop.set()

    def _run(self) -> None:
        next_t = now()
        while not self._stop.is_set():
            try:
                self._tick()
            except Exception as e:  # noqa: BLE001 - any driver error must stop the arm, not kill the thread silently
                self._abort(f"robot error: {type(e).__name__}: {e}")
                return
            if self.abort_reason is not None:
                return
            next_t += self.period
            late = now() - next_t
            if late > self.period:  # skip missed ticks instead of bursting them out
                skipped = int(late / self.period)
                self.overruns += skipped
                next_t += skipped * self.period
            delay = next_t - now()
            if delay > 0:
                time.sleep(delay)

    def _tick(self) -> None:
        t_host = now()
        t = t_host - self.t0
        st = self.robot.state()
        reason = self.safety.check_state(t_host, st)
        if reason is None and self.frame_times is not None:
            reason = self.safety.check_cameras(t_host, self.frame_times())
        with self._lock:
            target = self.layer.policy_target(t)
            cmd = self.layer.command(t, st.wrench[:3] if self.compensate else None)
        reason = reason or self.safety.check_command(cmd)
        if reason is not None:
            self._abort(reason)
            return
        self.robot.send_pose(cmd)
        self.tick_times.append(t_host)
        if self.on_tick is not None:
            self.on_tick(t, st, cmd, target, self.robot.frames())

    def period_stats(self) -> dict:
        """Median and p99 of |period - nominal| (seconds) over the sent commands."""
        d = np.diff(np.asarray(self.tick_times))
        if len(d) == 0:
            return {"ticks": len(self.tick_times), "period_median_s": float("nan"),
                    "err_median_s": float("nan"), "err_p99_s": float("nan"), "overruns": self.overruns}
        err = np.abs(d - self.period)
        return {"ticks": len(self.tick_times), "period_median_s": float(np.median(d)),
                "err_median_s": float(np.median(err)), "err_p99_s": float(np.percentile(err, 99)),
                "overruns": self.overruns}
