"""A physics shift: the hidden parameters drawn beyond the range the demos (and so the policies) saw.

Shift ``s`` draws each hidden parameter uniformly in ``[hi, hi + s * (hi - lo)]``, above the top of its training
range ``(lo, hi)``; 0 is the training range itself. Above, not either side (issue 42's "hi ... hi + 0.3 x
width"): for the switch and the button the top is the demanding end, so every shifted object needs more force
to actuate than any object of the demos did; for the box a heavier mass comes with a centre of mass nearer the
pivot, and its hold push stays inside the training range's (docs/tasks.md gives the numbers).
The draw takes the same random number as the in-range draw of that seed, so a shifted trial and its in-range
twin differ in their hidden parameters only (layout, sensor noise and latency draws are the seed's own).
"""
from __future__ import annotations

import math

# One range width beyond the top at most: a probe of robustness to a heavier / stiffer object, not another task
# (far beyond the range the objects leave what their MuJoCo models and rated force limits were built for).
MAX_PHYSICS_SHIFT = 1.0


def physics_shift_problem(value) -> str | None:
    """Why ``value`` is not a physics shift (a number in [0, MAX_PHYSICS_SHIFT]), or None when it is one."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f"must be a number, not {value!r}"
    if not math.isfinite(value) or not 0 <= value <= MAX_PHYSICS_SHIFT:
        return (f"must be between 0 (the training range) and {MAX_PHYSICS_SHIFT:g} (one range width beyond its "
                f"top), got {value!r}")
    return None


def check_physics_shift(value) -> float:
    """``value`` as a float, or a ValueError saying what a physics shift may be."""
    why = physics_shift_problem(value)
    if why:
        raise ValueError(f"physics_shift {why}")
    return float(value)


def drawn_range(lo: float, hi: float, shift: float) -> tuple[float, float]:
    """The interval a hidden parameter of training range (lo, hi) is drawn from under ``shift``."""
    return (lo, hi) if not shift else (hi, hi + shift * (hi - lo))
