"""Which action of a chunk is due now: the same clock-based indexing as FA-RDP's runtime (chunk index of
'now' since the chunk's first observation step, plus the latency steps), shared by the chunked baselines."""
from __future__ import annotations

from fardp.interfaces import GRID_HZ
from fardp.policies.fardp.config import TimingConfig


def due_index(tm: TimingConfig, mode: str, t_start: float, t_now: float) -> int:
    dt = tm.stride(mode) / GRID_HZ
    now_idx = max(int(round((t_now - t_start) / dt)), tm.now_index(mode))
    return min(now_idx + tm.latency(mode), tm.horizon(mode) - 1)
