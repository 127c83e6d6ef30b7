"""Long-running responses held at once (exports, event streams), capped per user and in all. Each API
process counts its own: with several replicas the lab-wide cap is the per-process one times the replicas."""
from __future__ import annotations

import threading
from collections.abc import Callable

from backend.errors import AppError

_lock = threading.Lock()


class Slots:
    """``kind`` names what is counted in the 429's message, with the two settings that size it."""

    def __init__(self, kind: str, per_user: int, total: int, per_user_setting: str, total_setting: str):
        self.kind, self.per_user, self.total = kind, per_user, total
        self.per_user_setting, self.total_setting = per_user_setting, total_setting
        self._lock = threading.Lock()
        self._running: dict[int, int] = {}

    def take(self, user_id: int) -> Callable[[], None]:
        """Reserve a slot for ``user_id`` (a 429 when none is free); returns the function that frees it (once,
        however often it is called)."""
        with self._lock:
            mine, everyone = self._running.get(user_id, 0), sum(self._running.values())
            if mine >= self.per_user:
                raise AppError(f"{self.kind}: {mine} of this user's {self.kind}s are open (at most {self.per_user} "
                               f"at once, {self.per_user_setting}); close one or wait for it to finish", 429, self.kind)
            if everyone >= self.total:
                raise AppError(f"{self.kind}: {everyone} {self.kind}s are open on this server (at most {self.total} "
                               f"at once, {self.total_setting}); try again shortly", 429, self.kind)
            self._running[user_id] = mine + 1
        released = False

        def release() -> None:
            nonlocal released
            with self._lock:
                if not released:
                    released = True
                    self._running[user_id] -= 1
                    if not self._running[user_id]:
                        del self._running[user_id]
        return release

    def running(self) -> int:
        with self._lock:
            return sum(self._running.values())


def of(app, kind: str, make: Callable[[object], Slots]) -> Slots:
    """The app's slots of ``kind``, made on first use by ``make(settings)``."""
    with _lock:
        table = getattr(app.state, "slots", None)
        if table is None:
            table = app.state.slots = {}
        if kind not in table:
            table[kind] = make(app.state.settings)
        return table[kind]
