"""The one small interface the real-robot runtime drives, and the clock every reading is stamped on.

A ``Robot`` reports the newest TCP pose and world-frame wrench (one :class:`RobotState`) and the newest
camera frames, each stamped with :func:`now` when it was measured, so that streams from different
devices line up on one clock. It takes TCP pose targets (the 100 Hz command, already force-compensated)
and can start, stop, and stop in an emergency. Implementations: :class:`fardp.rigs.sim_robot.SimRobot`
(the MuJoCo tasks, in real time) and :class:`fardp.robot.flexiv.FlexivRobot` (Flexiv RDK 2.1).
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

# One host clock for everything: monotonic (never jumps with NTP), seconds.
now = time.monotonic


class RobotError(RuntimeError):
    """The robot refused a request or is in a state the runtime cannot work with."""


@dataclass
class RobotState:
    t: float  # now() when measured
    tcp_pose: np.ndarray  # (7,) x y z qw qx qy qz, world frame
    wrench: np.ndarray  # (6,) external wrench the tool applies to the world, world frame, tared


@dataclass
class Frame:
    t: float  # now() when captured
    data: np.ndarray  # (H, W, 3) uint8 image, or (D,) float object poses for the "lowdim" stream


@runtime_checkable
class Robot(Protocol):
    name: str  # "sim" or "flexiv": stored with every trial

    def start(self) -> None:
        """Connect, clear faults, enable, tare, and enter Cartesian pose control; blocks until ready."""

    def stop(self) -> None:
        """Stop moving and hold (safe to call twice, and from any thread)."""

    def emergency_stop(self) -> None:
        """Stop at once without a controlled ramp (safety violations)."""

    def state(self) -> RobotState:
        """The newest TCP pose and wrench (non-blocking)."""

    def frames(self) -> dict[str, Frame]:
        """The newest frame of each camera stream ("rgb_wrist", "rgb_third", optionally "lowdim")."""

    def send_pose(self, pose: np.ndarray) -> None:
        """Send one TCP pose command (x y z qw qx qy qz) to the impedance controller."""
