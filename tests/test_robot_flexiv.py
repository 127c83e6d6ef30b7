"""The Flexiv adapter against a fake ``flexivrdk``: the RDK start-up sequence, commands at 100 Hz on the
real-clock command thread, and a wrench above the limit stops the arm and aborts the trial."""
from __future__ import annotations

import threading

import numpy as np
import pytest

from fardp.robot.flexiv import FlexivConfig, FlexivRobot
from fardp.robot.safety import SafetyConfig
from fardp.robot.trial import TrialConfig, run_trial
from robot_fakes import HoldPolicy, install_fake_flexivrdk


@pytest.fixture
def rdk(monkeypatch):
    return install_fake_flexivrdk(monkeypatch)


def test_startup_sequence(rdk):
    robot = FlexivRobot(FlexivConfig(serial="Rizon4s-000001"))
    robot.start()
    calls = rdk.instances[0].calls
    assert calls == ["Robot(Rizon4s-000001)", "ClearFault", "Enable", "SwitchMode(NRT_PRIMITIVE_EXECUTION)",
                     "ExecutePrimitive(ZeroFTSensor)", "SwitchMode(NRT_CARTESIAN_MOTION_FORCE)",
                     "SetCartesianImpedance", "SetMaxContactWrench"]


def test_missing_rdk_is_a_clear_error(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "flexivrdk", None)  # import raises ImportError
    with pytest.raises(Exception, match="flexivrdk 2.1"):
        FlexivRobot(FlexivConfig(serial="x")).start()


def test_commands_at_100hz_and_wrench_limit_aborts(rdk):
    robot = FlexivRobot(FlexivConfig(serial="Rizon4s-000001"))
    robot.start()
    fake = rdk.instances[0]
    fake.wrench = np.array([0.0, 0.0, 5.0, 0, 0, 0])  # in contact, below the limit
    # after ~1 s of normal running, a 60 N push (limit 40 N)
    timer = threading.Timer(1.0, lambda: setattr(fake, "wrench", np.array([0.0, 0.0, 60.0, 0, 0, 0])))
    timer.start()
    res = run_trial(robot, HoldPolicy(), TrialConfig(task="dual_button_press", max_seconds=5.0,
                                                     safety=SafetyConfig(max_force=40.0)))
    timer.cancel()
    rec = res.record
    assert rec.outcome == "aborted" and rec.source == "real"
    assert "wrench" in rec.abort_reason and "40.0 N" in rec.abort_reason
    assert "Stop" in fake.calls
    assert rec.duration_s < 3.0  # stopped at the violation, not at the time limit
    t = np.array([s[0] for s in fake.sent])
    assert len(t) > 50
    period = np.median(np.diff(t))
    assert period == pytest.approx(0.01, rel=0.2)  # 100 Hz, loosely: the host is loaded
    # force compensation went into the command: p_cmd_z = p_z - lambda * f_z (f_z ~ 5 N before the push)
    z = np.array([s[1][2] for s in fake.sent[10:60]])
    assert np.median(z) == pytest.approx(0.3 - 1e-4 * 5.0, abs=2e-4)
    # the traces a lab trial needs
    for ch in ("fz", "tcp_z", "cmd_z", "sigma", "mode", "latency_s", "command_period_s"):
        assert ch in rec.traces, ch
    assert np.max(rec.traces["fz"].values) < 40.0  # the violating sample stopped the arm before recording


def test_frozen_sensor_trips_the_watchdog(rdk):
    robot = FlexivRobot(FlexivConfig(serial="Rizon4s-000001"))
    robot.start()
    fake = rdk.instances[0]
    threading.Timer(0.5, lambda: setattr(fake, "freeze", True)).start()
    res = run_trial(robot, HoldPolicy(), TrialConfig(task="dual_button_press", max_seconds=4.0,
                                                     safety=SafetyConfig(stale_s=0.1)))
    assert res.record.outcome == "aborted" and res.record.abort_reason.startswith("watchdog")
    assert "Stop" in fake.calls


def test_ctrl_c_stops_the_robot_and_keeps_the_trial(rdk):
    import _thread
    import signal

    # Ctrl-C as an operator's terminal delivers it, whatever handler an earlier test in this process left
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    robot = FlexivRobot(FlexivConfig(serial="Rizon4s-000001"))
    robot.start()
    fake = rdk.instances[0]
    timer = threading.Timer(0.5, _thread.interrupt_main)  # what Ctrl-C does to the main thread
    timer.start()
    try:  # a long limit: on a loaded machine the timer may fire late, but it must still land inside the trial
        res = run_trial(robot, HoldPolicy(), TrialConfig(task="dual_button_press", max_seconds=30.0))
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
    assert res.interrupted and res.record.outcome == "aborted"
    assert res.record.abort_reason == "operator interrupt (Ctrl-C)"
    assert "Stop" in fake.calls and res.record.duration_s < 2.0
    n = len(fake.sent)
    import time

    time.sleep(0.1)
    assert len(fake.sent) == n  # no command after the stop


def test_wrench_is_tool_on_world_in_the_world_frame(rdk):
    """A TCP rotated 90 deg about z, pushed by the world along its own -x (tcp_wrench), reads as the tool
    pushing along world +y; a build with ext_wrench_in_world is read directly (sign flipped)."""
    import types

    robot = FlexivRobot(FlexivConfig(serial="Rizon4s-000001"))
    robot.start()
    fake = rdk.instances[0]
    q = [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)]
    fake.states = lambda: types.SimpleNamespace(tcp_pose=[0.4, 0, 0.3, *q], tcp_wrench=[-10.0, 0, 0, 0, 0, 0])
    np.testing.assert_allclose(robot.state().wrench[:3], [0, 10.0, 0], atol=1e-9)
    fake.states = lambda: types.SimpleNamespace(tcp_pose=[0.4, 0, 0.3, *q], tcp_wrench=[1.0] * 6,
                                                ext_wrench_in_world=[0, 0, -7.0, 0, 0, 0])
    np.testing.assert_allclose(robot.state().wrench[:3], [0, 0, 7.0], atol=1e-9)
