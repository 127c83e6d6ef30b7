"""The ``--task`` argument every command shares: a full task name or an alias, one help text, one error."""
from __future__ import annotations

import argparse

from fardp.vocabulary.tasks import TASK_HELP, UnknownTask, resolve_task


def add_task_argument(p: argparse.ArgumentParser, required: bool = True, default: str | None = None) -> None:
    p.add_argument("--task", required=required, default=default,
                   help=TASK_HELP + (f" [{default}]" if default else ""))


def task_of(args, command: str) -> str:
    """``args.task`` as its full name, stored back in ``args``; an unknown one ends the command naming the valid
    names (the one "unknown task" error of every command)."""
    try:
        args.task = resolve_task(args.task)
    except UnknownTask as e:
        raise SystemExit(f"fardp {command}: {e}") from None
    return args.task
