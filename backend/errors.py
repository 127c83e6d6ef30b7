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
