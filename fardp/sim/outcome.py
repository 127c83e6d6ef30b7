"""Automatic trial outcome: success, or which way a trial failed (categories of fardp.records).

Pure bookkeeping over per-tick facts, so the rules can be tested on constructed cases:

- knocked_front_block: an obstacle moved or tipped (immediately).
- other (detail ``excess_force``): the filtered contact force exceeded the object's rated limit.
- success: the object event happened (click / toggle / flip), the tool then let go for ``release_s``
  and the object is in its completed state.
- lost_contact: the tool touched the right place, then left it for ``lost_contact_s`` before the event
  (or the object fell back); at the time limit also when it is not touching the right place any more.
- wrong_contact_location: at the time limit, the tool pressed only on the wrong part of the object.
- timeout: at the time limit, anything else (never reached the object, or still pressing without effect).
"""
from __future__ import annotations

from dataclasses import dataclass

RUNNING, SUCCESS, FAILURE = "running", "success", "failure"


@dataclass
class OutcomeRules:
    release_s: float = 0.2
    lost_contact_s: float = 1.0
    wrong_contact_min_s: float = 0.1  # cumulative wrong-place contact that counts as a wrong contact
    force_filter_s: float = 0.03  # low-pass before the overload check: an impact spike is not a press


class OutcomeTracker:
    def __init__(self, force_limit: float, rules: OutcomeRules | None = None):
        self.force_limit = float(force_limit)
        self.rules = rules or OutcomeRules()
        self.status = RUNNING
        self.failure_category: str | None = None
        self.failure_detail: str | None = None
        self.event_seen = False
        self.touched_correct = False
        self.wrong_contact_s = 0.0
        self.last_correct_t = None
        self.filtered_force = 0.0
        self.peak_filtered_force = 0.0
        self.decided_t: float | None = None  # sim time at which the outcome was decided
        self._t = None

    @property
    def done(self) -> bool:
        return self.status != RUNNING

    def _fail(self, category: str, detail: str | None = None) -> None:
        self.status, self.failure_category, self.failure_detail = FAILURE, category, detail
        self.decided_t = self._t

    def _succeed(self) -> None:
        self.status, self.decided_t = SUCCESS, self._t

    def update(self, t: float, *, touching_correct: bool, touching_wrong: bool, event: bool, final_ok: bool,
               knocked: bool, contact_force: float, force_limit: float | None = None) -> None:
        """One tick. ``force_limit`` overrides the limit for this tick (it may depend on the object state)."""
        if self.done:
            return
        dt = 0.0 if self._t is None else max(t - self._t, 0.0)
        self._t = t
        a = min(dt / self.rules.force_filter_s, 1.0) if dt > 0 else 1.0
        self.filtered_force += a * (contact_force - self.filtered_force)
        self.peak_filtered_force = max(self.peak_filtered_force, self.filtered_force)
        if knocked:
            return self._fail("knocked_front_block")
        if self.filtered_force > (self.force_limit if force_limit is None else force_limit):
            return self._fail("other", "excess_force")
        if touching_correct:
            self.touched_correct = True
            self.last_correct_t = t
        if touching_wrong:
            self.wrong_contact_s += dt
        self.event_seen |= bool(event)
        if not self.touched_correct or touching_correct:
            return
        away = t - self.last_correct_t
        if self.event_seen and final_ok and away >= self.rules.release_s:
            self._succeed()
        elif away >= self.rules.lost_contact_s and not (self.event_seen and final_ok):
            self._fail("lost_contact")

    def finish(self, *, touching_correct: bool, final_ok: bool) -> None:
        """The time limit was reached: decide whatever is still open."""
        if self.done:
            return
        if self.event_seen and final_ok:
            self._succeed()
        elif not self.touched_correct and self.wrong_contact_s >= self.rules.wrong_contact_min_s:
            self._fail("wrong_contact_location")
        elif self.touched_correct and not touching_correct:
            self._fail("lost_contact")
        else:
            self._fail("timeout")
