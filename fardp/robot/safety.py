"""Safety limits checked on every 100 Hz command tick. Any violation stops the robot and ends the trial
as aborted with the returned reason; the checks are pure (state in, reason out) so they are tested
without a robot.

- workspace box: the measured TCP and the command must stay inside it (a command outside is never sent)
- maximum TCP speed, estimated over a short window (a single-sample difference is all noise)
- maximum contact wrench: force norm and torque norm of the measured world-frame wrench
- watchdog: sensor data older than ``stale_s`` (a frozen driver, a lagging simulator, a dead camera)
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from fardp.robot.base import RobotState


@dataclass
class SafetyConfig:
    workspace_lo: tuple[float, float, float] = (-1.0, -1.0, -0.2)  # m, world frame
    workspace_hi: tuple[float, float, float] = (1.0, 1.0, 1.2)
    max_speed: float = 0.3  # m/s
    speed_window_s: float = 0.05
    max_force: float = 40.0  # N
    max_torque: float = 8.0  # Nm
    stale_s: float = 0.15  # robot state older than this stops the robot
    camera_stale_s: float = 0.6  # a camera that has delivered before and then stops (0 = unchecked)


class SafetyMonitor:
    def __init__(self, cfg: SafetyConfig | None = None):
        self.cfg = cfg or SafetyConfig()
        self.reset()

    def reset(self) -> None:
        self._hist: deque[tuple[float, np.ndarray]] = deque()

    def _outside(self, p: np.ndarray) -> bool:
        return bool(np.any(p < np.asarray(self.cfg.workspace_lo)) or np.any(p > np.asarray(self.cfg.workspace_hi)))

    def check_state(self, t_now: float, st: RobotState) -> str | None:
        c = self.cfg
        age = t_now - st.t
        if age > c.stale_s:
            return f"watchdog: robot state is {age * 1e3:.0f} ms old (limit {c.stale_s * 1e3:.0f} ms)"
        p = np.asarray(st.tcp_pose[:3], dtype=np.float64)
        if not np.all(np.isfinite(p)) or not np.all(np.isfinite(st.wrench)):
            return "sensor: non-finite TCP pose or wrench"
        if self._outside(p):
            return f"workspace: TCP at {np.round(p, 3).tolist()} left the box {c.workspace_lo}..{c.workspace_hi}"
        f, tq = float(np.linalg.norm(st.wrench[:3])), float(np.linalg.norm(st.wrench[3:]))
        if f > c.max_force:
            return f"wrench: contact force {f:.1f} N above the limit {c.max_force:.1f} N"
        if tq > c.max_torque:
            return f"wrench: contact torque {tq:.2f} Nm above the limit {c.max_torque:.2f} Nm"
        h = self._hist
        if not h or st.t > h[-1][0]:
            h.append((st.t, p))
        while len(h) > 2 and h[-1][0] - h[1][0] >= c.speed_window_s:
            h.popleft()
        if len(h) >= 2 and h[-1][0] - h[0][0] >= c.speed_window_s:
            v = float(np.linalg.norm(h[-1][1] - h[0][1]) / (h[-1][0] - h[0][0]))
            if v > c.max_speed:
                return f"speed: TCP moving at {v:.2f} m/s, above the limit {c.max_speed:.2f} m/s"
        return None

    def check_command(self, cmd: np.ndarray) -> str | None:
        if not np.all(np.isfinite(cmd)):
            return "command: non-finite pose"
        if self._outside(np.asarray(cmd[:3])):
            return f"workspace: command {np.round(cmd[:3], 3).tolist()} outside the box {self.cfg.workspace_lo}..{self.cfg.workspace_hi}"
        return None

    def check_cameras(self, t_now: float, frame_times: dict[str, float]) -> str | None:
        if self.cfg.camera_stale_s <= 0:
            return None
        for name, t in frame_times.items():
            if t_now - t > self.cfg.camera_stale_s:
                return f"watchdog: camera {name} delivered no frame for {(t_now - t) * 1e3:.0f} ms"
        return None
