"""The observation side of the runtime: robot readings -> the observation dict a policy reads
(:mod:`fardp.interfaces`), the multi-rate recorder and the 30 Hz trace, all on the episode clock.

The command thread calls :meth:`SensorHub.on_tick` every 10 ms. Like the simulator, the 30 Hz streams
are sampled at the first tick at or after each grid instant and the camera streams are thinned to
10 Hz; every sample keeps the time it was *measured* (not the tick time), so jittered, out-of-phase
devices are recorded as they really were and readers align them by timestamp.
"""
from __future__ import annotations

import threading
from collections import deque

import numpy as np

from fardp.recorder import MultiRateRecorder
from fardp.interfaces import CAMERA_HISTORY, CAMERA_HZ, HISTORY, WRENCH_HZ
from fardp.robot.base import Frame, RobotState

TRACE_CHANNELS = ("tcp_x", "tcp_y", "tcp_z", "cmd_x", "cmd_y", "cmd_z", "target_x", "target_y", "target_z",
                  "fx", "fy", "fz", "tx", "ty", "tz")
CAMERA_SLACK = 0.2  # keep a frame once 80 % of the 10 Hz period has passed (a 30 fps camera jitters)


class SensorHub:
    def __init__(self, t0: float, recorder: MultiRateRecorder | None = None):
        self.t0 = t0  # host time of episode t = 0
        self.recorder = recorder
        self._lock = threading.Lock()
        self._next_grid = 0.0
        self._wrench: deque = deque(maxlen=HISTORY)
        self._pose: deque = deque(maxlen=HISTORY)
        self._images: dict[str, deque] = {}
        self._last_kept: dict[str, float] = {}
        self._last_seen: dict[str, float] = {}  # newest frame time per stream (host clock), for the watchdog
        self.trace_rows: list = []
        self._latest_pose: np.ndarray | None = None

    def on_tick(self, t_tick: float, st: RobotState, cmd: np.ndarray, target: np.ndarray,
                frames: dict[str, Frame]) -> None:
        """One command tick: ``t_tick`` on the episode clock; readings stamped on the host clock."""
        ts = st.t - self.t0
        with self._lock:
            self._latest_pose = st.tcp_pose.copy()  # "tcp_pose" of an observation is the newest, not the grid's
            if t_tick >= self._next_grid - 1e-9:
                if not self._wrench or ts > self._wrench[-1][0]:
                    self._wrench.append((ts, st.wrench.copy()))
                    self._pose.append(st.tcp_pose.copy())
                self.trace_rows.append((ts, *st.tcp_pose[:3], *cmd[:3], *target[:3], *st.wrench))
                if self.recorder is not None:
                    self.recorder.add("wrench", ts, st.wrench)
                    self.recorder.add("tcp_pose", ts, st.tcp_pose)
                    self.recorder.add("tcp_target", ts, target)
                while self._next_grid <= t_tick + 1e-9:
                    self._next_grid += 1.0 / WRENCH_HZ
            for name, f in frames.items():
                self._last_seen[name] = f.t
                tf = f.t - self.t0
                last = self._last_kept.get(name)
                if last is not None and tf < last + (1 - CAMERA_SLACK) / CAMERA_HZ:
                    continue
                self._last_kept[name] = tf
                self._images.setdefault(name, deque(maxlen=CAMERA_HISTORY)).append((tf, f.data))
                if self.recorder is not None:
                    self.recorder.add(name, tf, f.data)

    @property
    def ready(self) -> bool:
        return bool(self._wrench)

    def frame_times(self) -> dict[str, float]:
        return dict(self._last_seen)

    def obs(self, t: float) -> dict:
        """The observation at episode time ``t`` (histories padded at the start by repetition)."""
        with self._lock:
            w = list(self._wrench)
            poses = list(self._pose)
            images = {k: list(v) for k, v in self._images.items()}
            latest = self._latest_pose
        if not w:
            raise RuntimeError("no robot state sampled yet")
        w = [w[0]] * (HISTORY - len(w)) + w
        poses = [poses[0]] * (HISTORY - len(poses)) + poses
        obs = {"t": float(t), "tcp_pose": (latest if latest is not None else poses[-1]).copy(), "tcp_pose_hist": np.asarray(poses),
               "wrench": np.asarray([s for _, s in w]), "wrench_t": np.asarray([s for s, _ in w])}
        cam_t = None
        for name, fr in images.items():
            fr = [fr[0]] * (CAMERA_HISTORY - len(fr)) + fr
            obs[name] = np.stack([d for _, d in fr])
            cam_t = np.asarray([s for s, _ in fr]) if cam_t is None else cam_t
        if cam_t is not None:
            obs["image_t"] = cam_t
        return obs

    def trace(self) -> dict[str, np.ndarray]:
        rows = np.asarray(self.trace_rows, dtype=np.float64).reshape(-1, 1 + len(TRACE_CHANNELS))
        return {"t": rows[:, 0], **{n: rows[:, i + 1] for i, n in enumerate(TRACE_CHANNELS)}}
