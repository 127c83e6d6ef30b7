"""Test doubles of the robot runtime (not a test module): a fake ``flexivrdk`` 2.1 module that records
every call, and trivial policies."""
from __future__ import annotations

import sys
import threading
import time
import types

import numpy as np

from fardp.interfaces import PolicyStep

HOME = np.array([0.4, 0.0, 0.3, 1.0, 0.0, 0.0, 0.0])


class FakeStates:
    def __init__(self, pose, wrench):
        self.tcp_pose = list(pose)
        self.tcp_wrench = list(wrench)


class FakeRdkRobot:
    """Mirrors the flexivrdk.Robot calls the adapter makes; ``calls`` lists them in order."""

    def __init__(self, serial, module):
        self.serial = serial
        self.m = module
        self.calls: list[str] = [f"Robot({serial})"]
        self.sent: list[tuple[float, list]] = []
        self._fault, self._enabled, self._mode = True, False, None
        self.wrench = np.zeros(6)
        self.rng = np.random.default_rng(0)
        self.lock = threading.Lock()
        self.freeze = False
        self._frozen_state = None
        module.instances.append(self)

    def fault(self):
        return self._fault

    def ClearFault(self):
        self.calls.append("ClearFault")
        self._fault = False

    def Enable(self):
        self.calls.append("Enable")
        self._enabled = True

    def operational(self):
        return self._enabled and not self._fault

    def SwitchMode(self, mode):
        self.calls.append(f"SwitchMode({mode})")
        self._mode = mode

    def ExecutePrimitive(self, name, params):
        assert self._mode == self.m.Mode.NRT_PRIMITIVE_EXECUTION, "primitives need primitive mode"
        self.calls.append(f"ExecutePrimitive({name})")

    def primitive_states(self):
        return {"terminated": True}

    def SetCartesianImpedance(self, k, z):
        assert self._mode == self.m.Mode.NRT_CARTESIAN_MOTION_FORCE
        assert len(k) == 6 and len(z) == 6
        self.calls.append("SetCartesianImpedance")

    def SetMaxContactWrench(self, w):
        assert len(w) == 6
        self.calls.append("SetMaxContactWrench")

    def SendCartesianMotionForce(self, pose, wrench=None):
        assert self._mode == self.m.Mode.NRT_CARTESIAN_MOTION_FORCE and self._enabled
        assert len(pose) == 7
        with self.lock:
            self.sent.append((time.monotonic(), list(pose)))

    def Stop(self):
        self.calls.append("Stop")

    def states(self):
        if self.freeze and self._frozen_state is not None:
            return self._frozen_state
        noise = self.rng.normal(0, 0.05, 6)  # real F/T data always carries noise
        s = FakeStates(HOME, -(self.wrench + noise))  # the RDK reports the world-on-tool wrench
        self._frozen_state = s
        return s


def install_fake_flexivrdk(monkeypatch) -> types.ModuleType:
    m = types.ModuleType("flexivrdk")
    m.Mode = types.SimpleNamespace(IDLE="IDLE", NRT_PRIMITIVE_EXECUTION="NRT_PRIMITIVE_EXECUTION",
                                   NRT_CARTESIAN_MOTION_FORCE="NRT_CARTESIAN_MOTION_FORCE")
    m.instances = []
    m.Robot = lambda serial: FakeRdkRobot(serial, m)
    monkeypatch.setitem(sys.modules, "flexivrdk", m)
    return m


class HoldPolicy:
    """Asks to stay where the arm is (a stand-in for a trained policy: the runtime is under test)."""

    def __init__(self, hold: float = 1 / 30, latency: float = 0.0):
        self.hold, self.latency = hold, latency
        self.calls = 0

    def reset(self):
        self.calls = 0

    def act(self, obs):
        self.calls += 1
        if self.latency:
            time.sleep(self.latency)
        return PolicyStep(target=np.asarray(obs["tcp_pose"]).copy(), hold=self.hold,
                          info={"sigma": 1.0, "mode": "h", "inference_s": self.latency})
