"""Operator prompts of a robot session (reset the scene, start, stop, judge). ``--yes`` answers every
prompt with its default so that tests and scripted runs need no terminal."""
from __future__ import annotations

import sys
import threading


class Operator:
    def __init__(self, interactive: bool = True, out=sys.stderr):
        self.interactive = interactive
        self.out = out
        self._stop = threading.Event()
        self._reader: threading.Thread | None = None  # the stop-key thread, blocked on stdin

    def say(self, msg: str) -> None:
        print(msg, file=self.out, flush=True)

    def _release_stdin(self) -> None:
        # A trial that ended on its own leaves the stop-key thread blocked on stdin; let it take one
        # Enter first, or it and the next prompt would race for the operator's answer.
        if self._reader is not None and self._reader.is_alive():
            self.say("trial over -- press Enter")
            self._stop.wait()
        self._reader = None

    def ask(self, msg: str, default: str = "") -> str:
        if not self.interactive:
            return default
        self._release_stdin()
        try:
            return input(msg).strip().lower() or default
        except EOFError:  # stdin closed: behave as non-interactive from now on
            self.interactive = False
            return default

    def wait_start(self, what: str) -> bool:
        """True to start the next trial, False to end the session."""
        return self.ask(f"{what} -- Enter to start, q to quit: ", "") != "q"

    def arm_stop_key(self) -> None:
        """While a trial runs, Enter stops it (read on a side thread; the trial polls ``stop_requested``)."""
        self._stop.clear()
        if not self.interactive:
            return
        self.say("running -- Enter stops the trial, Ctrl-C stops the robot and the session")

        def wait():
            try:
                sys.stdin.readline()
            except (OSError, ValueError):
                return
            self._stop.set()

        self._reader = threading.Thread(target=wait, daemon=True)
        self._reader.start()

    def stop_requested(self) -> bool:
        return self._stop.is_set()

    def judge(self) -> dict:
        """The operator's verdict; empty leaves the trial for annotation in the dashboard."""
        a = self.ask("outcome? [s]uccess / [f]ailure / Enter: leave it to the annotators: ", "")
        if a.startswith("s"):
            return {"outcome": "success"}
        if a.startswith("f"):
            return {"outcome": "failure", "failure_category": "other"}
        return {}
