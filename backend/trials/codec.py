"""Packed trace arrays: base64 of little-endian float32/float64, or a JSON list of floats.

Every check names the field it rejects (``trials[2].traces[5].values``), so that an uploader
can tell exactly what was wrong.
"""
from __future__ import annotations

import base64
import binascii

import numpy as np
from starlette.responses import JSONResponse

from backend.errors import AppError

try:  # orjson writes numpy arrays directly; the fallback converts to lists first
    import orjson
except ImportError:  # pragma: no cover
    orjson = None

DTYPES = {"f4": "<f4", "f8": "<f8"}


def decode_array(data: str | list[float], dtype: str, field: str) -> np.ndarray:
    if isinstance(data, str):
        try:
            raw = base64.b64decode(data, validate=True)
        except (binascii.Error, ValueError):
            raise AppError(f"{field}: not valid base64", 422, field) from None
        itemsize = np.dtype(DTYPES[dtype]).itemsize
        if len(raw) % itemsize:
            raise AppError(f"{field}: {len(raw)} bytes is not a whole number of {dtype} values", 422, field)
        arr = np.frombuffer(raw, dtype=DTYPES[dtype])
    else:
        try:
            arr = np.asarray(data, dtype=DTYPES[dtype])
        except (TypeError, ValueError):
            raise AppError(f"{field}: expected a list of numbers", 422, field) from None
        if arr.ndim != 1:
            raise AppError(f"{field}: expected a flat list of numbers", 422, field)
    if not np.isfinite(arr).all():
        bad = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise AppError(f"{field}: value at index {bad} is NaN or infinite", 422, field)
    return arr


def encode_array(arr: np.ndarray, dtype: str = "f8") -> str:
    return base64.b64encode(np.ascontiguousarray(arr, dtype=DTYPES[dtype]).tobytes()).decode()


class ArrayJSONResponse(JSONResponse):
    """JSON with numpy arrays inside (trace reads)."""

    def render(self, content) -> bytes:
        if orjson is not None:
            return orjson.dumps(content, option=orjson.OPT_SERIALIZE_NUMPY)
        return super().render(_lists(content))


def _lists(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, dict):
        return {k: _lists(v) for k, v in obj.items()}
    return obj
