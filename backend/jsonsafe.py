"""Strict JSON for everything the lab stores or streams: NaN and ±Inf are not JSON (PostgreSQL's JSON type
refuses them, and a browser's ``JSON.parse`` fails on a bare ``NaN``), so they become null where the lab
writes numbers it did not validate (training metrics), and are refused where a client sends them."""
from __future__ import annotations

import math


def finite(obj):
    """``obj`` with every non-finite float replaced by None (dicts, lists and tuples walked)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite(v) for v in obj]
    return obj


def first_non_finite(obj, path: str = "") -> str | None:
    """The dotted path of the first NaN/Inf inside ``obj`` (``info.calib[2]``), or None."""
    if isinstance(obj, float):
        return None if math.isfinite(obj) else path
    if isinstance(obj, dict):
        for k, v in obj.items():
            found = first_non_finite(v, f"{path}.{k}" if path else str(k))
            if found is not None:
                return found
    if isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            found = first_non_finite(v, f"{path}[{i}]")
            if found is not None:
                return found
    return None
