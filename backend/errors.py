"""One error type for every expected failure, answered by one handler as ``{"detail": message}``."""
from __future__ import annotations

from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse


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
