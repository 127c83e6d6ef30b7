"""``FlexivRobot``: a Flexiv Rizon arm through ``flexivrdk`` 2.1, plus OpenCV cameras.

``flexivrdk`` is imported only when a robot is started (it has wheels for CPython 3.10 and 3.12 only,
installed by the ``robot`` extra). Start-up follows the RDK's own sequence: connect by serial, clear a
fault, enable and wait until operational, zero the F/T sensor with the ``ZeroFTSensor`` primitive (the
arm must be out of contact), then switch to non-real-time Cartesian motion-force control and set the
impedance and the controller's own contact-wrench limit (a second line of defence behind
:mod:`fardp.robot.safety`). Each 100 Hz command is one ``SendCartesianMotionForce`` (pure motion: the
force compliance comes from the impedance and from the runtime's p_cmd = p_policy - lambda f_ext).
"""
from __future__ import annotations

import importlib
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from fardp.geometry import quat_to_mat
from fardp.robot.base import Frame, RobotError, RobotState, now
from fardp.robot.cameras import CameraConfig, OpenCVCamera


@dataclass
class FlexivConfig:
    serial: str  # e.g. "Rizon4s-123456"
    # Cartesian impedance: translational N/m, rotational Nm/rad; damping ratios
    stiffness: tuple[float, ...] = (1500.0, 1500.0, 1500.0, 100.0, 100.0, 100.0)
    damping: tuple[float, ...] = (0.7,) * 6
    max_contact_wrench: tuple[float, ...] = (40.0, 40.0, 40.0, 10.0, 10.0, 10.0)
    # The runtime wants the wrench the tool applies to the world, in the world frame. The RDK reports the
    # external wrench applied *on* the TCP (hence the sign), as ``ext_wrench_in_world`` (world frame)
    # where the build has it, else as ``tcp_wrench`` in the TCP frame (rotated here by the TCP pose).
    wrench_field: str = "auto"  # "auto" | "ext_wrench_in_world" | "tcp_wrench"
    wrench_sign: float = -1.0
    cameras: list[CameraConfig] = field(default_factory=list)
    timeout_s: float = 20.0  # for each blocking start-up step


def import_rdk():
    try:
        return importlib.import_module("flexivrdk")
    except ImportError as e:
        raise RobotError("the Flexiv robot needs flexivrdk 2.1 (CPython 3.10 or 3.12): "
                         "pip install 'fardp[robot]'") from e


class FlexivRobot:
    name = "flexiv"

    def __init__(self, cfg: FlexivConfig):
        self.cfg = cfg
        self.rdk = None
        self.robot = None
        self.cameras = [OpenCVCamera(c) for c in cfg.cameras]
        self._lock = threading.Lock()  # the RDK object is shared by the command and policy threads
        self._stopped = True
        self._last_raw: tuple | None = None
        self._last_change_t = 0.0

    # ---- lifecycle ---------------------------------------------------------------------------
    def start(self) -> None:
        """Safe to call before every trial: it re-tares the F/T sensor (the arm must be out of contact)
        and re-enters motion-force mode after a stop."""
        rdk = self.rdk = self.rdk or import_rdk()
        r = self.robot = self.robot or rdk.Robot(self.cfg.serial)
        if r.fault():
            r.ClearFault()
            self._wait(lambda: not r.fault(), "clear the fault (check the e-stop and the pendant)")
        r.Enable()
        self._wait(r.operational, "become operational after Enable")
        r.SwitchMode(rdk.Mode.NRT_PRIMITIVE_EXECUTION)
        r.ExecutePrimitive("ZeroFTSensor", {})
        self._wait(lambda: bool(r.primitive_states().get("terminated", False)), "zero the F/T sensor")
        r.SwitchMode(rdk.Mode.NRT_CARTESIAN_MOTION_FORCE)
        r.SetCartesianImpedance(list(self.cfg.stiffness), list(self.cfg.damping))
        r.SetMaxContactWrench(list(self.cfg.max_contact_wrench))
        for cam in self.cameras:
            if cam._thread is None:
                cam.start()
        self._stopped = False

    def _wait(self, ready, what: str) -> None:
        deadline = time.monotonic() + self.cfg.timeout_s
        while not ready():
            if time.monotonic() > deadline:
                raise RobotError(f"Flexiv {self.cfg.serial}: did not {what} within {self.cfg.timeout_s:.0f} s")
            time.sleep(0.01)

    def stop(self) -> None:
        with self._lock:
            self._stopped = True
            if self.robot is not None:
                self.robot.Stop()

    def emergency_stop(self) -> None:
        # The RDK has no separate software e-stop: Stop() halts the motion at once; refusing further
        # commands keeps a late command from the 100 Hz thread from moving the arm again.
        self.stop()

    def close(self) -> None:
        self.stop()
        for cam in self.cameras:
            cam.stop()

    # ---- the Robot interface -----------------------------------------------------------------
    def state(self) -> RobotState:
        if self.robot is None:
            raise RobotError("FlexivRobot: not started")
        with self._lock:
            s = self.robot.states()
        pose = np.asarray(s.tcp_pose, dtype=np.float64)
        field = self.cfg.wrench_field
        if field == "auto":
            field = "ext_wrench_in_world" if hasattr(s, "ext_wrench_in_world") else "tcp_wrench"
        raw_wrench = getattr(s, field)
        wrench = self.cfg.wrench_sign * np.asarray(raw_wrench, dtype=np.float64)
        if field == "tcp_wrench":
            rot = quat_to_mat(pose[3:7])
            wrench = np.concatenate([rot @ wrench[:3], rot @ wrench[3:]])
        # The RDK gives no sample time; real sensor data always carries noise, so a reading that stays
        # bit-identical keeps the time it last changed and the watchdog sees a frozen stream as stale.
        raw = (tuple(s.tcp_pose), tuple(raw_wrench))
        t = now()
        if raw != self._last_raw:
            self._last_raw, self._last_change_t = raw, t
        return RobotState(t=self._last_change_t, tcp_pose=pose, wrench=wrench)

    def frames(self) -> dict[str, Frame]:
        return {c.cfg.name: c.latest for c in self.cameras if c.latest is not None}

    def send_pose(self, pose: np.ndarray) -> None:
        with self._lock:
            if self._stopped:
                return
            self.robot.SendCartesianMotionForce([float(x) for x in pose])
