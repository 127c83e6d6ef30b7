"""The scripted multimodal demonstrator: a :class:`fardp.interfaces.Policy` that threads one of the four
lanes (uniformly at random, or a forced one) and then presses reactively on the measured wrench.

It sees what a camera could: the episode's layout (obstacle and object positions). It never reads the
hidden physical parameters; in contact it advances the target slowly along +x and stops when the object
gives way, judged from the measured wrench (the push force collapses after its peak) or from
proprioception (the impedance lag between target and tool shrinks as the tool lurches after a snap), or
when the tool has travelled the task's maximum push distance (travel criterion). Then, after a
task-specific follow-through, it holds the target and retracts.

The approach follows a fixed time schedule shared by all lanes (start -> before the obstacle row ->
after it -> lined up with the contact point), so demonstrations of different lanes are time-aligned:
averaging them per timestep gives the centre line, which runs into the centre post.
"""
from __future__ import annotations

import numpy as np

from fardp.records import LANES
from fardp.interfaces import GRID_HZ, PolicyStep
from fardp.sim.tasks.base import LANE_HEIGHT, OBSTACLES

# approach schedule (s): start -> P (before the row) -> Q (after the row) -> A (lined up, 3 cm short)
SEGMENT_S = (1.4, 1.2, 1.4)
ROW_CLEARANCE = 0.07  # m before/after the obstacle row centre where the path turns
STANDOFF = 0.03  # m short of the contact point where pushing starts
SEEK_SPEED = 0.04  # m/s while still short of the expected contact
PRESS_SPEED = 0.02  # m/s once close to or in contact
CONTACT_FORCE = 0.8  # N of measured push force that counts as contact
GIVE_MIN_PEAK = 1.2  # N: a collapse counts only after at least this much push
GIVE_SAMPLES = 2  # consecutive policy steps the collapse must last
LAG_DROP = 0.0006  # m the impedance lag may shrink before it counts as the object giving way
RETRACT_S = 1.0
QUAT = np.array([1.0, 0.0, 0.0, 0.0])
STALL_PUSH_SPEED = 0.01  # m/s target pace in "stall" mode once in contact
STALL_MIN_TRAVEL = 0.004  # m the object must have moved before the tool stopping counts as a stall
STALL_SPEED_RATIO = 0.2  # tool slower than this fraction of the press speed = stalled against the stop
PHASES = ("approach", "push", "follow", "hold", "retract", "done")


def smoothstep(a: float) -> float:
    a = min(max(a, 0.0), 1.0)
    return a * a * (3 - 2 * a)


class ScriptedDemonstrator:
    """``env`` gives the layout at ``reset()`` (call it after ``env.reset``); ``lane`` (or the reset option
    ``lane``) forces a lane, otherwise one is drawn uniformly at random per episode."""

    def __init__(self, env, lane: str | None = None, seed: int | None = None, hz: float = GRID_HZ):
        if lane is not None and lane not in LANES:
            raise ValueError(f"unknown lane {lane!r}; lanes: {', '.join(LANES)}")
        self.env = env
        self.forced_lane = lane
        self.rng = np.random.default_rng(seed)
        self.dt = 1.0 / hz
        self.lane: str | None = None

    def reset(self, seed: int | None = None) -> None:  # the lane comes from its own rng or the env option
        layout = self.env.layout
        forced = self.forced_lane or getattr(self.env, "requested_lane", None)  # constructor, else reset option
        if forced is not None and forced not in LANES:
            raise ValueError(f"unknown lane {forced!r}; lanes: {', '.join(LANES)}")
        self.lane = forced or LANES[int(self.rng.integers(len(LANES)))]
        row_x = float(np.mean([layout.obstacles[n][0] for n in OBSTACLES]))
        y = layout.lane_y(self.lane)
        self.contact = np.asarray(layout.contact, dtype=np.float64)
        self.waypoints = [np.asarray(layout.start, dtype=np.float64),
                          np.array([row_x - ROW_CLEARANCE, y, LANE_HEIGHT]),
                          np.array([row_x + ROW_CLEARANCE, y, LANE_HEIGHT]),
                          self.contact + [-STANDOFF, 0.0, 0.0]]
        self.times = np.concatenate([[0.0], np.cumsum(SEGMENT_S)])
        self.phase = "approach"
        self.push_x = self.waypoints[-1][0]
        self.peak = 0.0
        self.contact_tcp_x = None
        self.give_count = 0
        self.peak_lag = 0.0
        self.last_tcp_x = None
        self.moving_force = 0.0
        self.stall_count = 0
        self.fx_bias = 0.0
        self.fx_low = 0.0
        self.t_phase = 0.0
        self.hold_pos = None

    def _approach_target(self, t: float) -> np.ndarray:
        i = int(np.searchsorted(self.times, t, side="right")) - 1
        if i >= len(self.waypoints) - 1:
            return self.waypoints[-1].copy()
        a = smoothstep((t - self.times[i]) / (self.times[i + 1] - self.times[i]))
        return (1 - a) * self.waypoints[i] + a * self.waypoints[i + 1]

    def act(self, obs: dict) -> PolicyStep:
        t = float(obs["t"]) + self.dt  # the target this step should reach at the end of its hold
        if self.phase == "approach":  # free motion: whatever the sensor reads now is bias (re-tare)
            self.fx_bias = float(np.mean(obs["wrench"][-10:, 0]))
        newest = obs["wrench"][-3:, 0] - self.fx_bias
        # push force along +x: contact needs the two newest samples above threshold; peak and collapse
        # are judged on a 3-sample mean, so neither one noisy sample nor contact chatter decides anything
        self.fx_low, fx = float(np.min(newest[-2:])), float(np.mean(newest))
        tcp = obs["tcp_pose"][:3]
        pos = self._step(t, fx, tcp)
        return PolicyStep(target=np.concatenate([pos, QUAT]), hold=self.dt,
                          info={"phase": PHASES.index(self.phase), "done": float(self.phase == "done")})

    def _step(self, t: float, fx: float, tcp: np.ndarray) -> np.ndarray:
        if self.phase == "approach":
            if t < self.times[-1]:
                return self._approach_target(t)
            self.phase = "push"
        if self.phase in ("push", "follow"):
            return self._push(t, fx, tcp)
        if self.phase == "hold":
            if t - self.t_phase >= self.env.task.hold_s:
                self.phase, self.t_phase = "retract", t
            return self.hold_pos.copy()
        if self.phase == "retract":
            a = smoothstep((t - self.t_phase) / RETRACT_S)
            if a >= 1.0:
                self.phase = "done"
            return (1 - a) * self.hold_pos + a * self.waypoints[-1]
        return self.waypoints[-1].copy()

    def _push(self, t: float, fx: float, tcp: np.ndarray) -> np.ndarray:
        close = self.push_x >= self.contact[0] - 0.008 or self.contact_tcp_x is not None
        self.push_x += (PRESS_SPEED if close else SEEK_SPEED) * self.dt
        if self.contact_tcp_x is None and self.fx_low > CONTACT_FORCE:
            self.contact_tcp_x = float(tcp[0])
        if self.contact_tcp_x is not None and self.phase == "push" and self.env.task.contact_mode == "stall":
            return self._push_until_stall(t, fx, tcp)
        if self.contact_tcp_x is not None and self.phase == "push":
            self.peak = max(self.peak, fx)
            collapsed = self.peak > GIVE_MIN_PEAK and fx < self.env.task.give_ratio * self.peak
            # the tool catching up with the slowly advancing target also means the object gave way:
            # while the object resists, the impedance lag (target - tool) only grows
            lag = self.push_x - float(tcp[0])
            if self.peak > GIVE_MIN_PEAK:  # only once pressing for real, not while still settling onto it
                self.peak_lag = max(self.peak_lag, lag)
            lurch = self.env.task.detect_lag_drop and self.peak_lag > 0 and self.peak_lag - lag > LAG_DROP
            self.give_count = self.give_count + 1 if collapsed else 0
            travelled = float(tcp[0]) - self.contact_tcp_x
            if lurch or self.give_count >= GIVE_SAMPLES or travelled >= self.env.task.max_push_travel:
                self.phase, self.follow_from = "follow", self.push_x
        if self.phase == "follow":  # a little further at the same pace, so the object goes all the way
            travelled = float(tcp[0]) - self.contact_tcp_x
            if self.push_x - self.follow_from >= self.env.task.follow_through or travelled >= self.env.task.max_push_travel:
                return self._ease_off(t, tcp)
        elif self.push_x > self.contact[0] + self.env.task.max_push_travel:
            return self._ease_off(t, tcp)  # nothing there: give up rather than drive on
        return np.array([self.push_x, self.contact[1], self.contact[2]])

    def _push_until_stall(self, t: float, fx: float, tcp: np.ndarray) -> np.ndarray:
        """Stall criterion: the tool follows the slowly advancing target while the object moves, and stops
        when the object meets its end stop (proprioception). Then hold it there with the force it needed
        just before: the target that far ahead of the tool, not more."""
        self.push_x -= (PRESS_SPEED - STALL_PUSH_SPEED) * self.dt  # slower in contact: the stall is caught early
        x = float(tcp[0])
        speed = (x - self.last_tcp_x) / self.dt if self.last_tcp_x is not None else STALL_PUSH_SPEED
        self.last_tcp_x = x
        travelled = x - self.contact_tcp_x
        if speed > 0.5 * STALL_PUSH_SPEED:
            self.moving_force = fx  # the push the object needs while it is still moving
        stalled = travelled > STALL_MIN_TRAVEL and speed < STALL_SPEED_RATIO * STALL_PUSH_SPEED
        self.stall_count = self.stall_count + 1 if stalled else 0
        if self.stall_count >= 2 or travelled >= self.env.task.max_push_travel:
            k = self.env.stiffness
            ahead = max(self.moving_force, 0.0) * (1.0 + k * self.env.cfg.force_comp_lambda) / k
            self.hold_pos = np.array([x + ahead, self.contact[1], self.contact[2]])
            self.phase, self.t_phase = "hold", t
            return self.hold_pos.copy()
        return np.array([self.push_x, self.contact[1], self.contact[2]])

    def _ease_off(self, t: float, tcp: np.ndarray) -> np.ndarray:
        # stop advancing and hold the target where it is: once the object has given way, the tool
        # settles against its end stop with what is left of the impedance lag, and the press is held
        self.hold_pos = np.array([self.push_x, self.contact[1], self.contact[2]])
        self.phase, self.t_phase = "hold", t
        return self.hold_pos.copy()
