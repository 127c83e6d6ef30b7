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

    def reset(self, seed=None):
        self.calls = 0

    def act(self, obs):
        self.calls += 1
        if self.latency:
            time.sleep(self.latency)
        return PolicyStep(target=np.asarray(obs["tcp_pose"]).copy(), hold=self.hold,
                          info={"sigma": 1.0, "mode": "h", "inference_s": self.latency})


def write_untrained_run(folder, preset: str = "tiny", action_scale: float = 0.002, overrides=()):
    """A run folder with a Stage 1 checkpoint of random weights, in the format training writes, so the
    deploy command loads it like a trained run. A small action scale keeps its targets near the TCP
    (the runtime is under test, not the policy). ``overrides``: the run's config (its checkpoints' copy
    and ``RUN/config.yaml``, as a command writes it)."""
    from pathlib import Path

    import torch

    from fardp.config import to_dict
    from fardp.data.windows import Normalizer
    from fardp.experiment import load_experiment
    from fardp.policies.fardp.model import FARDPModel
    from fardp import rundir

    cfg = load_experiment(preset, list(overrides))
    torch.manual_seed(0)
    model = FARDPModel(cfg.model, lowdim_dim=13, n_cameras=len(cfg.data.cameras))
    z9, o9 = np.zeros(9), np.ones(9)
    nz = Normalizer({"action": {"shift": z9, "scale": o9 * action_scale}, "proprio": {"shift": z9, "scale": o9},
                     "wrench": {"shift": np.zeros(6), "scale": np.ones(6)},
                     "lowdim": {"shift": np.zeros(13), "scale": np.ones(13)}})
    nz.stats["action"]["scale"][3:] = 1.0  # the 6D rotation is not rescaled (as training does)
    path = Path(folder) / "stage1" / "stage1.pt"
    path.parent.mkdir(parents=True, exist_ok=True)
    rundir.save_atomic({"stage": "stage1", "method": "fardp", "config": to_dict(cfg),
                            "state": {"ema": {"model": model.state_dict()}},
                            "model_kwargs": {"lowdim_dim": 13, "n_cameras": len(cfg.data.cameras)},
                            "normalizer": nz.state_dict(), "task": "dual_button_press"}, path)
    from fardp.policies.fardp.indicator import IndicatorHead

    kw = {"d_backbone": cfg.model.d_model, "d_model": cfg.stage2.d_model, "n_layers": cfg.stage2.n_layers,
          "n_heads": cfg.stage2.n_heads}
    p2 = Path(folder) / "stage2" / "stage2.pt"  # an indicator too, so sigma and mode are real channels
    p2.parent.mkdir(parents=True, exist_ok=True)
    rundir.save_atomic({"stage": "stage2", "method": "fardp", "config": to_dict(cfg),
                            "head": IndicatorHead(**kw).state_dict(), "head_kwargs": kw}, p2)
    if overrides:
        from fardp.experiment import write_run_config

        write_run_config(cfg, folder)
    return Path(folder)
