"""Moved to :mod:`fardp.sim.rollout` (the simulator's closed loop: the demos stage runs it too); re-exported
here for old imports."""
from fardp.sim.rollout import *  # noqa: F401,F403
