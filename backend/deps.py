"""Request dependencies: the one session per request (the only place that commits) and auth."""
from __future__ import annotations

from collections.abc import AsyncIterator, Callable
from typing import Annotated

from fastapi import Depends, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool

from backend.auth import service as auth_service
from backend.auth.models import ROLES, User
from backend.errors import AppError
from backend.settings import Settings


def after_commit(session: Session, fn: Callable[[], None]) -> None:
    """Run ``fn`` once the request's transaction has committed (e.g. send a Celery task)."""
    session.info.setdefault("after_commit", []).append(fn)


async def _session(request: Request) -> AsyncIterator[Session]:
    # Creating a Session does no I/O, so it happens on the event loop; the blocking end of the
    # request (commit or rollback, close) runs in one worker-thread hop.
    session = request.app.state.session_factory()
    try:
        yield session
    except BaseException:
        await run_in_threadpool(_rollback_and_close, session)
        raise
    callbacks = await run_in_threadpool(_commit_and_close, session)
    for fn in callbacks:  # e.g. a broker send: it may block for seconds when the broker is down
        await run_in_threadpool(fn)


def _commit_and_close(session: Session) -> list[Callable[[], None]]:
    try:
        session.commit()
        return session.info.pop("after_commit", [])
    except BaseException:
        session.rollback()
        raise
    finally:
        session.close()


def _rollback_and_close(session: Session) -> None:
    try:
        session.rollback()
    finally:
        session.close()


# scope="function": commit before the response is sent, so a failed commit is a 500, never a 2xx.
SessionDep = Annotated[Session, Depends(_session, scope="function")]


def get_settings_dep(request: Request) -> Settings:
    return request.app.state.settings


SettingsDep = Annotated[Settings, Depends(get_settings_dep)]


def token_from(request: Request) -> str | None:
    header = request.headers.get("authorization", "")
    if header.lower().startswith("bearer "):
        return header[7:].strip()
    # EventSource (SSE) in a browser cannot set headers; the dashboard passes ?token=
    return request.query_params.get("token") or request.cookies.get("fardp_token")


def _authenticate(request: Request, session: Session) -> User:
    token = token_from(request)
    if not token:
        raise AppError("missing API token (Authorization: Bearer <token>)", 401)
    user = auth_service.user_for_token(session, token)
    if user is None:
        raise AppError("invalid or revoked API token", 401)
    return user


# Declares the bearer scheme in the OpenAPI spec (Swagger's Authorize button) on every operation that needs a
# token; auto_error=False because a missing token is answered by _authenticate, in the API's own error shape.
bearer_scheme = HTTPBearer(auto_error=False, scheme_name="bearer",
                           description="an API token: `fardp-lab token NAME --role viewer|annotator|admin`")


def require(role: str):
    """One dependency that authenticates and checks the role (one thread hop, one query)."""
    need = ROLES.index(role)

    def check(request: Request, session: SessionDep,
              _bearer: Annotated[HTTPAuthorizationCredentials | None, Depends(bearer_scheme)]) -> User:
        user = _authenticate(request, session)
        if ROLES.index(user.role) < need:
            raise AppError(f"role {role} required (this token's user {user.name!r} is {user.role})", 403)
        return user

    return check


Viewer = Annotated[User, Depends(require("viewer"))]
Annotator = Annotated[User, Depends(require("annotator"))]
Admin = Annotated[User, Depends(require("admin"))]
