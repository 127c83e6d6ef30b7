"""One error type for every expected failure, answered by one handler as ``{"detail": message}``."""
from __future__ import annotations

from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse
from pydantic import BaseModel, ConfigDict


class ErrorOut(BaseModel):
    """Every 4xx body: ``detail`` says what is wrong and names the field (``body.trials[2].uid: ...``)."""

    model_config = ConfigDict(extra="allow")  # e.g. a 409 on a re-upload adds "differs" and "trial_id"
    detail: str
    field: str | None = None
    errors: list[dict] | None = None  # 422 from request validation: each error's location and message


ERROR_STATUSES = {
    "400": "bad request", "401": "missing, invalid or revoked token", "403": "the token's role may not do this",
    "404": "not found", "409": "conflicts with the stored state", "413": "request body too large",
    "422": "invalid input (the message names the field)",
}


class AppError(Exception):
    def __init__(self, message: str, status: int = 400, field: str | None = None, extra: dict | None = None):
        super().__init__(message)
        self.message = message
        self.status = status
        self.field = field
        self.extra = extra or {}


class NotFound(AppError):
    def __init__(self, what: str, key):
        super().__init__(f"{what} {key} not found", 404)


def get_or_404(session, model, key, what: str):
    """The row of ``model`` with primary key ``key``, or NotFound naming it as ``what``."""
    row = session.get(model, key)
    if row is None:
        raise NotFound(what, key)
    return row


def install_error_handler(app: FastAPI) -> None:
    @app.exception_handler(AppError)
    async def _handle(_request: Request, exc: AppError):
        body = {"detail": exc.message}
        if exc.field:
            body["field"] = exc.field
        body.update(exc.extra)
        return JSONResponse(body, status_code=exc.status)


# What a pydantic error type says, in words, from its context (``ctx``); a type missing here keeps pydantic's own
# message with "Input should" turned into "must".
_PHRASES = {
    "greater_than_equal": "must be ≥ {ge}", "greater_than": "must be > {gt}",
    "less_than_equal": "must be ≤ {le}", "less_than": "must be < {lt}",
    "missing": "is required", "string_too_short": "must be at least {min_length} character(s)",
    "string_too_long": "must be at most {max_length} characters", "too_short": "must have at least {min_length} item(s)",
    "too_long": "must have at most {max_length} items", "int_parsing": "must be a whole number",
    "int_type": "must be a whole number", "float_parsing": "must be a number", "float_type": "must be a number",
    "bool_parsing": "must be true or false", "string_pattern_mismatch": "must match {pattern}",
    "extra_forbidden": "is not a known field", "json_invalid": "is not valid JSON",
}
# Where the value came from, left out of the field's name ("body.seed" is the form's "seed").
_SOURCES = ("body", "query", "path", "header", "cookie")


def field_name(loc) -> str:
    """``("body", "traces", 0, "rate_hz")`` -> ``traces[0].rate_hz``; the request part itself stays (``body``)."""
    parts = list(loc)
    if len(parts) > 1 and parts[0] in _SOURCES:
        parts = parts[1:]
    out = ""
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out or "request"


def in_words(error: dict) -> str:
    """One pydantic error as ``field: what is wrong``, e.g. ``seed: must be ≥ 0``."""
    phrase = _PHRASES.get(error.get("type", ""))
    try:
        msg = phrase.format(**(error.get("ctx") or {})) if phrase else None
    except (KeyError, IndexError):
        msg = None
    if msg is None:
        text = str(error.get("msg", "is invalid"))
        msg = text.replace("Input should", "must", 1) if text.startswith("Input should") else text
    return f"{field_name(error.get('loc', ()))}: {msg}"


def validation_body(errors: list[dict], shown: int = 5, listed: int = 20) -> dict:
    """The 422 answer to a request that does not validate: ``detail`` names each field in words, ``field`` is the
    first one's location (dotted, as forms look it up) and ``errors`` lists each with its location and message."""
    first = errors[0]["loc"] if errors else ()
    return {"detail": "; ".join(in_words(e) for e in errors[:shown]), "field": ".".join(map(str, first)),
            "errors": [{"loc": list(e["loc"]), "msg": in_words(e).split(": ", 1)[-1]} for e in errors[:listed]]}
