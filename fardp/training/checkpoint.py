"""Checkpoint I/O moved to :mod:`fardp.rundir` (ground floor: the trainers write a run and the policies load
it); re-exported here for old imports."""
from fardp.rundir import FORMAT, load, save_atomic, sha256  # noqa: F401
