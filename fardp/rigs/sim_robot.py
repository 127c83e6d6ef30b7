"""``SimRobot``: a MuJoCo contact task behind the :class:`~fardp.robot.base.Robot` interface, in real time.

A physics thread keeps simulated time level with the host clock (10 ms control ticks); readings are
stamped ``t0 + sim_time``, so a simulator that falls behind shows up as stale data to the watchdog,
exactly like a lagging sensor would. Commands arrive already force-compensated from the runtime's own
100 Hz command layer, so the environment's internal layer is switched to pass-through (no second
compensation, no interpolation: each command is applied as it is, like the robot's controller does).
"""
from __future__ import annotations

import dataclasses
import threading
import time

import numpy as np

from fardp.robot.base import Frame, RobotError, RobotState, now
from fardp.sim.config import SimConfig
from fardp.sim.env import CAMERAS, CONTROL_DT, make_env

MAX_CATCH_UP_S = 0.1  # at most this much sim time per loop, so an overloaded host lags instead of spiralling


class SimRobot:
    name = "sim"

    def __init__(self, task: str, cfg: SimConfig | None = None, seed: int = 0):
        cfg = dataclasses.replace(cfg or SimConfig(), force_compensation=False, end_on_success=False)
        self.env = make_env(task, cfg)
        self.seed = seed
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._running = False
        self._frozen = False  # after stop/emergency stop: physics runs on, commands are ignored
        self._t0 = 0.0
        self._state: RobotState | None = None
        self._frames: dict[str, Frame] = {}
        self._last_frame_t = -1.0
        self.commands_received = 0

    # ---- lifecycle ---------------------------------------------------------------------------
    def reset_scene(self, seed: int | None = None) -> None:
        """A new scene (the simulator's version of the operator resetting the cell)."""
        with self._lock:
            if seed is not None:
                self.seed = seed
            self.env.reset(seed=self.seed)
            self._t0 = now()
            self._frozen = False
            self._last_frame_t = -1.0
            self._frames = {}
            self._publish()

    def start(self) -> None:
        if self._state is None:
            self.reset_scene()
        if self._thread is None:
            self._running = True
            self._thread = threading.Thread(target=self._physics, name="sim-robot", daemon=True)
            self._thread.start()
        self._frozen = False

    def stop(self) -> None:
        with self._lock:
            self._hold_here()

    def emergency_stop(self) -> None:
        self.stop()

    def close(self) -> None:
        self._running = False
        if self._thread is not None:
            self._thread.join(2.0)
            self._thread = None
        self.env.close()

    # ---- the Robot interface -----------------------------------------------------------------
    def state(self) -> RobotState:
        st = self._state
        if st is None:
            raise RobotError("SimRobot: not started")
        return st

    def frames(self) -> dict[str, Frame]:
        return dict(self._frames)

    def send_pose(self, pose: np.ndarray) -> None:
        with self._lock:
            if self._frozen:
                return
            # hold 0: the env's own command layer passes the pose straight to the carriage
            self.env.commands.set_target(self.env.data.time, np.asarray(pose, dtype=np.float64), 0.0)
            self.commands_received += 1

    # ---- simulator extras (not part of Robot) ------------------------------------------------
    def outcome(self) -> dict:
        """The simulator's automatic judgement of the running trial (the env's info dict)."""
        with self._lock:
            return self.env._info()

    @property
    def done(self) -> bool:
        return self.env.outcome.done or self.env._timed_out()

    # ---- internals ---------------------------------------------------------------------------
    def _hold_here(self) -> None:
        self.env.commands.set_target(self.env.data.time, self.env.tcp_pose(), 0.0)
        self._frozen = True

    def _physics(self) -> None:
        while self._running:
            with self._lock:
                behind = (now() - self._t0) - self.env.data.time
                n = int(min(behind, MAX_CATCH_UP_S) / CONTROL_DT)
                for _ in range(n):  # physics runs on past the outcome: the runtime decides when to end
                    self.env._control_tick()
                self._publish()
            time.sleep(CONTROL_DT / 2)

    def _publish(self) -> None:
        env = self.env
        t = self._t0 + env.data.time
        self._state = RobotState(t=t, tcp_pose=env.tcp_pose(), wrench=np.array(env._measured, dtype=np.float64))
        frame = env._image_hist[-1] if env._image_hist else None
        if frame is not None and frame["t"] > self._last_frame_t:
            self._last_frame_t = frame["t"]
            ft = self._t0 + frame["t"]
            frames = dict(self._frames)
            for cam in CAMERAS:
                if cam in frame:
                    frames[f"rgb_{cam}"] = Frame(ft, frame[cam])
            if "lowdim" in frame:
                frames["lowdim"] = Frame(ft, frame["lowdim"])
            self._frames = frames
