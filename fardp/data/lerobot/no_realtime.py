"""Run a call in a thread that cannot raise scheduling priority.

SVT-AV1 (the LeRobot video codec, through PyAV) checks once per process whether it may create threads at
SCHED_FIFO priority 99, and when it may (root, or CAP_SYS_NICE) it creates every encoder thread that way and
leaves the calling thread at SCHED_FIFO 99 too. Every process started from that thread afterwards inherits
it: a lab worker that exported a dataset then runs its trainings, demos and evaluations as real-time tasks,
where one busy thread starves the others on its core (a pinned `fardp demos` pool never finished). The call
runs in a short-lived helper thread whose effective CAP_SYS_NICE is dropped (capabilities are per thread on
Linux, and threads it creates inherit the reduced set), so the codec's check fails and nothing is raised.
"""
from __future__ import annotations

import ctypes
from concurrent.futures import ThreadPoolExecutor
from typing import Callable, TypeVar

T = TypeVar("T")

CAP_SYS_NICE = 23
_LINUX_CAPABILITY_VERSION_3 = 0x20080522


class _CapHeader(ctypes.Structure):
    _fields_ = [("version", ctypes.c_uint32), ("pid", ctypes.c_int)]


class _CapData(ctypes.Structure):
    _fields_ = [("effective", ctypes.c_uint32), ("permitted", ctypes.c_uint32), ("inheritable", ctypes.c_uint32)]


def drop_sys_nice_in_this_thread() -> bool:
    """Clear CAP_SYS_NICE from the calling thread's effective set. False where there is nothing to clear
    or no capget/capset (not Linux): then the thread could not raise priority in the first place, or the
    platform has no such capability."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        capget, capset = libc.capget, libc.capset
    except (OSError, AttributeError):
        return False
    header = _CapHeader(_LINUX_CAPABILITY_VERSION_3, 0)  # pid 0: this thread
    data = (_CapData * 2)()
    if capget(ctypes.byref(header), data) != 0 or not data[0].effective & (1 << CAP_SYS_NICE):
        return False
    data[0].effective &= ~(1 << CAP_SYS_NICE)
    return capset(ctypes.byref(header), data) == 0


def call_without_realtime_priority(fn: Callable[..., T], *args, **kwargs) -> T:
    """``fn(*args, **kwargs)`` in a fresh helper thread without CAP_SYS_NICE; its result, or its exception."""
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="fardp-no-realtime",
                            initializer=drop_sys_nice_in_this_thread) as helper:
        return helper.submit(fn, *args, **kwargs).result()


__all__ = ["call_without_realtime_priority", "drop_sys_nice_in_this_thread"]
