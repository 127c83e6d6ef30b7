"""Moved to :mod:`fardp.records` (ground floor: the simulator, the robot, the evaluation and the lab all
produce or read one TrialRecord); re-exported here for old imports."""
from fardp.records import *  # noqa: F401,F403
from fardp.records import _default  # noqa: F401
