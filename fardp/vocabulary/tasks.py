"""The three contact-rich tasks (paper §V-A), their short aliases and the one "unknown task" error.

Every command takes a full name or an alias (``fardp eval --task button``) through :func:`resolve_task`; the
lab's API, which stores what ran, takes the full names. ``fardp.sim.tasks`` implements them."""
from __future__ import annotations

BOX_FLIP = "dual_box_flip"
SWITCH_TOGGLE = "dual_switch_toggle"
BUTTON_PRESS = "dual_button_press"
TASK_NAMES = (BOX_FLIP, SWITCH_TOGGLE, BUTTON_PRESS)
ALIASES = {"box": BOX_FLIP, "switch": SWITCH_TOGGLE, "button": BUTTON_PRESS}
TASK_LABELS = {BOX_FLIP: "Box", SWITCH_TOGGLE: "Switch", BUTTON_PRESS: "Button"}  # the paper tables' columns
DEFAULT_TASK = BUTTON_PRESS  # the quickest of the three: what a command or job without --task runs
TASK_HELP = f"{' | '.join(TASK_NAMES)} (or {'/'.join(ALIASES)})"


class UnknownTask(KeyError, ValueError):
    """A task name that is neither a task nor an alias (a KeyError for lookups, a ValueError for parsers)."""

    def __str__(self) -> str:  # KeyError's own would quote the whole message
        return str(self.args[0]) if self.args else ""


def resolve_task(name: str) -> str:
    """The full task name of ``name`` (a full name or an alias); :class:`UnknownTask` names the valid ones."""
    full = ALIASES.get(name, name)
    if full not in TASK_NAMES:
        raise UnknownTask(f"unknown task {name!r}; known tasks: {', '.join(TASK_NAMES)} "
                          f"(aliases: {', '.join(f'{k}={v}' for k, v in ALIASES.items())})")
    return full
