"""How many torch intra-op threads a process runs with, and how they wait: one policy for every CLI command,
worker job and benchmark.

A process gets the cores it is given: the CPU affinity mask (``os.sched_getaffinity``), capped by the cgroup
CPU quota (``cpu.max`` in cgroup v2, ``cpu.cfs_quota_us`` in v1), shared among the worker's ``--concurrency``
pool processes. A stage asks for its config's ``threads`` (e.g. ``stage1.optim.threads``); an explicit
``--threads`` for the whole process (``FARDP_THREADS``) replaces that; either is capped at the share.

OpenMP threads wait passively (``OMP_WAIT_POLICY=PASSIVE``): torch's libgomp otherwise spins at every barrier
for a thread that the kernel has not scheduled, and a 2-thread Stage 1 beside one busy core ran 20x slower
(docs/benchmarks.md, "Threads"). libgomp reads the variable once, when torch loads it, so
:func:`configure_process` runs at process start, before ``import torch``: in ``fardp.cli.main``, the worker's
Celery app and the benchmarks. ``KMP_BLOCKTIME`` is Intel OpenMP's and this torch build does not read it.
"""
from __future__ import annotations

import math
import os
import sys
from pathlib import Path

THREADS_ENV = "FARDP_THREADS"  # an explicit --threads for the whole process
CONCURRENCY_ENV = "FARDP_CONCURRENCY"  # pool processes sharing the cores (the worker's --concurrency)
WAIT_POLICY = {"OMP_WAIT_POLICY": "PASSIVE"}
CGROUP_ROOT = Path("/sys/fs/cgroup")


def _positive_int(value) -> int | None:
    try:
        n = int(value)
    except (TypeError, ValueError):
        return None
    return n if n >= 1 else None


def cgroup_cpu_limit(root: Path = CGROUP_ROOT) -> float | None:
    """The cgroup's CPU quota in cores (e.g. 1.5), or None where there is none."""
    try:
        quota, period = (root / "cpu.max").read_text().split()[:2]  # v2: "max 100000" or "150000 100000"
        return None if quota == "max" else int(quota) / int(period)
    except (OSError, ValueError):
        pass
    try:
        quota = int((root / "cpu" / "cpu.cfs_quota_us").read_text())  # v1: -1 when unlimited
        period = int((root / "cpu" / "cpu.cfs_period_us").read_text())
        return None if quota <= 0 or period <= 0 else quota / period
    except (OSError, ValueError):
        return None


def affinity_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # not Linux
        return os.cpu_count() or 1


def usable_cores(affinity: int | None = None, quota: float | None = None, root: Path = CGROUP_ROOT) -> int:
    """The cores this process may run on: the affinity mask, capped by the cgroup quota (whole cores only:
    a thread on a fractional core is throttled mid-barrier and stalls the others)."""
    cores = affinity_cores() if affinity is None else affinity
    limit = cgroup_cpu_limit(root) if quota is None else quota
    if limit is not None:
        cores = min(cores, max(1, math.floor(limit)))
    return max(1, cores)


def decide_threads(requested: int | None = None, *, explicit: int | None = None, concurrency: int = 1,
                   cores: int | None = None) -> int:
    """The intra-op threads for one stage: ``explicit`` (the process's --threads) or else ``requested`` (the
    config's), capped at this process's share of the usable cores; neither given: the whole share."""
    share = max(1, (usable_cores() if cores is None else cores) // max(1, concurrency))
    want = explicit or requested
    return share if not want else max(1, min(int(want), share))


def threads_for(requested: int | None = None, environ=os.environ) -> int:
    """:func:`decide_threads` for this process, with its --threads and concurrency from the environment."""
    return decide_threads(requested, explicit=_positive_int(environ.get(THREADS_ENV)),
                          concurrency=_positive_int(environ.get(CONCURRENCY_ENV)) or 1)


def set_wait_policy(environ=os.environ) -> None:
    """The passive OpenMP wait policy, for torch loaded after this (in this process or its children)."""
    for key, value in WAIT_POLICY.items():
        environ.setdefault(key, value)


def configure_process(threads: int | None = None, concurrency: int | None = None, environ=os.environ) -> int:
    """At process start, before torch is imported: record --threads / --concurrency for this process and its
    children, set the passive OpenMP wait policy and torch's starting thread count; returns that count.
    An OMP_WAIT_POLICY already in the environment is left as it is (a deliberate choice)."""
    if threads is not None:
        environ[THREADS_ENV] = str(int(threads))
    if concurrency is not None:
        environ[CONCURRENCY_ENV] = str(int(concurrency))
    set_wait_policy(environ)
    n = threads_for(None, environ)
    environ.setdefault("OMP_NUM_THREADS", str(n))  # what torch starts with, for code that never asks
    return n


def apply(requested: int | None = None) -> int:
    """Set torch's intra-op threads by the policy; returns the number set (record it with the stage)."""
    import torch

    n = threads_for(requested)
    if torch.get_num_threads() != n:
        torch.set_num_threads(n)
    return n


def current() -> int | None:
    """The threads torch runs with now (None where torch is not loaded): what a finished stage ran with."""
    torch = sys.modules.get("torch")
    return None if torch is None else int(torch.get_num_threads())


def report() -> dict:
    """What a stage ran with, for its record: threads and the OpenMP wait policy."""
    return {"threads": current(), "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY")}
