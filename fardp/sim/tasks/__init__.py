"""Task registry: name (``fardp.vocabulary.tasks``) -> task module (``fardp/sim/tasks/<name>.py`` beside ``<name>.xml``).

Modules are imported on first use so listing tasks is cheap."""
from __future__ import annotations

import importlib

from fardp.sim.tasks.base import ContactTask
from fardp.vocabulary.tasks import resolve_task


def get_task(name: str) -> ContactTask:
    """A fresh task object for ``name`` (full name or the short alias box/switch/button); an unknown name
    raises :class:`fardp.vocabulary.tasks.UnknownTask` (a KeyError) listing the known ones."""
    module = importlib.import_module(f"fardp.sim.tasks.{resolve_task(name)}")
    return type(module.TASK)()
