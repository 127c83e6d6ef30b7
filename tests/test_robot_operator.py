"""Operator prompts: Enter stops a running trial, and a trial that ended on its own does not let the
stop-key thread swallow the answer to the next prompt."""
import io
import sys
import time

from fardp.robot.operator import Operator


def test_prompts_share_stdin_with_the_stop_key(monkeypatch):
    monkeypatch.setattr(sys, "stdin", io.StringIO("\n\ns\nq\n"))
    op = Operator(interactive=True, out=io.StringIO())
    assert op.wait_start("trial 1")  # Enter: start
    op.arm_stop_key()
    deadline = time.monotonic() + 2
    while not op.stop_requested() and time.monotonic() < deadline:
        time.sleep(0.01)
    assert op.stop_requested()  # Enter: stop
    assert op.judge() == {"outcome": "success"}  # "s"
    assert not op.wait_start("trial 2")  # "q": end the session


def test_non_interactive_answers_defaults():
    op = Operator(interactive=False, out=io.StringIO())
    assert op.wait_start("x") and op.judge() == {} and op.ask("keep? ", "y") == "y"
    op.arm_stop_key()
    assert not op.stop_requested()
