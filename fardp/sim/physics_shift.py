"""A physics shift: the hidden parameters drawn beyond the range the demos (and so the policies) saw.

Shift ``s`` draws each hidden parameter uniformly in ``[hi, hi + s * (hi - lo)]``, above the top of its training
range ``(lo, hi)``; 0 is the training range itself. Above, not either side: for every parameter of the three
tasks the top of the range is the demanding end (a heavier box, a stiffer button, a firmer detent), so a shift
asks for more force than any demo used, which is the direction a policy that "presses softly" fails in.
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
