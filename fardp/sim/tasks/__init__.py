"""Task registry: name -> task module (``fardp/sim/tasks/<name>.py`` beside ``<name>.xml``).

Modules are imported on first use so listing tasks is cheap."""
from __future__ import annotations

import importlib

from fardp.sim.tasks.base import ContactTask

TASK_NAMES = ("dual_box_flip", "dual_switch_toggle", "dual_button_press")
ALIASES = {"box": "dual_box_flip", "switch": "dual_switch_toggle", "button": "dual_button_press"}


def get_task(name: str) -> ContactTask:
    """A fresh task object for ``name`` (full name or the short alias box/switch/button)."""
    full = ALIASES.get(name, name)
    if full not in TASK_NAMES:
        raise KeyError(f"unknown task {name!r}; known tasks: {', '.join(TASK_NAMES)} "
                       f"(aliases: {', '.join(f'{k}={v}' for k, v in ALIASES.items())})")
    module = importlib.import_module(f"fardp.sim.tasks.{full}")
    return type(module.TASK)()
