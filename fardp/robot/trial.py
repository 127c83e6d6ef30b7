"""One deployed trial: the policy thread (Alg. 1 via ``policy.act``) and the 100 Hz command thread run
side by side on the robot until the trial ends; the result is a :class:`fardp.records.TrialRecord`
with the same traces as a simulated trial, plus the multi-rate episode in the recorder.

A trial ends when the time limit passes, the operator stops it (``should_stop``), the simulator decides
it (``SimRobot.done``), a safety check fires, the policy raises, or Ctrl-C is pressed. The last three end
it as ``aborted`` with ``abort_reason``; Ctrl-C is re-raised after the robot is stopped and the trial is
built, so the caller can still save it.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from fardp.control.command_layer import DEFAULT_LAMBDA, CommandLayer
from fardp.recorder import MultiRateRecorder
from fardp.records import Trace, TrialRecord, call_channels, policy_info
from fardp.interfaces import COMMAND_HZ, Policy
from fardp.robot.base import Robot, now
from fardp.robot.control import CommandThread
from fardp.robot.safety import SafetyConfig, SafetyMonitor
from fardp.robot.sensing import SensorHub


@dataclass
class TrialConfig:
    task: str
    method: str = "fardp"
    max_seconds: float = 10.0
    force_comp_lambda: float = DEFAULT_LAMBDA
    force_compensation: bool = True
    command_hz: float = COMMAND_HZ
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    source: str = "real"  # every trial of the robot runtime waits in the annotation queue (see README)


class PolicyThread:
    """Asks the policy for a target, hands it to the command thread, waits the step's ``hold``."""

    def __init__(self, policy: Policy, hub: SensorHub, commands: CommandThread, t0: float):
        self.policy, self.hub, self.commands, self.t0 = policy, hub, commands, t0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="policy", daemon=True)
        self.error: str | None = None
        self.done = False  # the policy said so (step.info["done"])
        self.call_t: list[float] = []
        self.calls: dict[str, list[float]] = {"latency_s": []}

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(5.0)

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                t_obs = now() - self.t0
                obs = self.hub.obs(t_obs)
                t_call = now()
                step = self.policy.act(obs)
                lat = now() - t_call
                if self._stop.is_set():
                    return
                self.commands.set_target(step.target, step.hold)
                self._log(t_obs, lat, step.info or {})
                if (step.info or {}).get("done"):
                    self.done = True
                self._stop.wait(max(float(step.hold), 1e-3))
        except Exception as e:  # noqa: BLE001 - reported as the trial's abort reason
            self.error = f"policy error: {type(e).__name__}: {e}"

    def _log(self, t: float, lat: float, info: dict) -> None:
        self.call_t.append(t)
        self.calls["latency_s"].append(lat)
        for k, v in call_channels(info).items():
            self.calls.setdefault(k, []).append(v)


@dataclass
class TrialResult:
    record: TrialRecord
    recorder: MultiRateRecorder
    interrupted: bool = False  # Ctrl-C ended it (the caller should stop after saving)


def run_trial(robot: Robot, policy: Policy, cfg: TrialConfig, *, seed: int | None = None,
              should_stop: Callable[[], bool] | None = None, judge: Callable[[], dict] | None = None,
              recorder: MultiRateRecorder | None = None, config: dict | None = None) -> TrialResult:
    """Run one trial on a started robot. ``judge()`` returns the outcome fields of a trial that was not
    aborted (the simulator's verdict, or the operator's answer); without it the outcome is left for
    annotation as a provisional failure/"other"."""
    recorder = recorder or MultiRateRecorder()
    recorder.reset()
    policy.reset()
    safety = SafetyMonitor(cfg.safety)
    t0 = now()
    hub = SensorHub(t0, recorder)
    layer = CommandLayer(cfg.force_comp_lambda, cfg.command_hz)
    layer.reset(0.0, robot.state().tcp_pose)
    cmd = CommandThread(robot, layer, safety, t0, compensate=cfg.force_compensation, on_tick=hub.on_tick,
                        frame_times=hub.frame_times)
    pol = PolicyThread(policy, hub, cmd, t0)
    reason, interrupted, ended_by = None, False, "time limit"
    cmd.start()
    try:
        while not hub.ready and cmd.running:  # the first tick gives the policy its first observation
            time.sleep(0.002)
        pol.start()
        while True:
            if cmd.abort_reason or not cmd.running:
                reason = cmd.abort_reason or "command thread ended"
                break
            if pol.error:
                reason = pol.error
                break
            if now() - t0 >= cfg.max_seconds:
                break
            if pol.done:
                ended_by = "policy"
                break
            if getattr(robot, "done", False):
                ended_by = "simulator"
                break
            if should_stop is not None and should_stop():
                ended_by = "operator"
                break
            time.sleep(0.01)
    except KeyboardInterrupt:
        reason, interrupted = "operator interrupt (Ctrl-C)", True
    finally:
        pol.stop()
        cmd.stop()
        if reason and cmd.abort_reason is None:
            robot.emergency_stop()
        else:
            robot.stop()
    duration = now() - t0
    verdict = {} if reason else (judge() if judge is not None else {})
    record = _record(cfg, hub, pol, cmd, robot, reason, verdict, duration, seed, ended_by, config or {})
    return TrialResult(record, recorder, interrupted)


def _record(cfg, hub, pol, cmd, robot, reason, verdict, duration, seed, ended_by, config) -> TrialRecord:
    tr = hub.trace()
    t = tr.pop("t")
    traces = {k: Trace(t, v) for k, v in tr.items()}
    call_t = np.asarray(pol.call_t)
    for k, vals in pol.calls.items():
        vals = np.asarray(vals, dtype=np.float64)
        if len(vals) != len(call_t):  # a channel the policy reports only sometimes has no timestamps
            continue
        ok = np.isfinite(vals)  # e.g. sigma is NaN without a Stage 2 indicator: no point, not a NaN point
        if ok.any():
            traces[k] = Trace(call_t[ok], vals[ok])
    ticks = np.asarray(cmd.tick_times)
    if len(ticks) > 1:  # the command loop's own timing, for spotting an overloaded host afterwards
        traces["command_period_s"] = Trace(ticks[1:] - hub.t0, np.diff(ticks))
    lat = np.asarray(pol.calls["latency_s"])
    if reason:
        outcome, category = "aborted", "other"
    else:
        outcome = verdict.get("outcome", "failure")
        category = None if outcome == "success" else verdict.get("failure_category") or "other"
    return TrialRecord(
        task=cfg.task, method=cfg.method, outcome=outcome, source=cfg.source, seed=seed,
        failure_category=category, lane=verdict.get("lane"), duration_s=float(duration), abort_reason=reason,
        info={"robot": robot.name, "ended_by": "safety/abort" if reason else ended_by,
              "latency_mean_s": float(lat.mean()) if len(lat) else 0.0,
              "latency_max_s": float(lat.max()) if len(lat) else 0.0, "policy_calls": int(len(lat)),
              "command_loop": cmd.period_stats(), "recorder_dropped": dict(hub.recorder.dropped) if hub.recorder else {},
              **({"failure_detail": verdict["failure_detail"]} if verdict.get("failure_detail") else {}),
              **policy_info(pol.policy)},
        config=config, traces=traces)
