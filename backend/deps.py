"""Request dependencies: the one session per request (the only place that commits) and auth."""
from __future__ import annotations

from collections.abc import AsyncIterator, Callable
from typing import Annotated

from fastapi import Depends, Request
from fastapi.security import APIKeyCookie, HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool

from backend.auth import service as auth_service
from backend.auth import session as web_session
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
    return request.query_params.get("token")


def _authenticate(request: Request, session: Session) -> User:
    """The bearer token (or ``?token=``), else the session cookie (``backend.auth.session``). The token id
    goes to ``request.state.token_id``: a viewer ticket and a long-lived stream name their credential by it."""
    token = token_from(request)
    if token:
        found = auth_service.live_token(session, token)
        if found is None:
            raise AppError("invalid or revoked API token", 401)
        user, request.state.token_id = found
        return user
    cookie = request.cookies.get(web_session.COOKIE)
    if not cookie:
        raise AppError("missing API token (Authorization: Bearer <token>)", 401)
    token_id = web_session.token_id(request.app.state.settings, cookie)
    user = None if token_id is None else auth_service.user_for_token_id(session, token_id)
    if user is None:
        raise AppError("expired or revoked session: sign in again", 401)
    if request.method not in web_session.SAFE_METHODS and not request.headers.get(web_session.CSRF_HEADER):
        raise AppError(f"a request authenticated by the session cookie must send the {web_session.CSRF_HEADER} "
                       f"header to {request.method} (or use Authorization: Bearer)", 403)
    request.state.token_id = token_id
    return user


# Declares the bearer scheme in the OpenAPI spec (Swagger's Authorize button) on every operation that needs a
# token; auto_error=False because a missing token is answered by _authenticate, in the API's own error shape.
bearer_scheme = HTTPBearer(auto_error=False, scheme_name="bearer",
                           description="an API token: `fardp-lab token NAME --role viewer|annotator|admin`")
# ... and the session cookie, the other way in (set by POST /session; GET links the browser opens itself)
cookie_scheme = APIKeyCookie(name=web_session.COOKIE, auto_error=False, scheme_name="session",
                             description="set by POST /api/v1/session; unsafe methods also need the "
                                         f"{web_session.CSRF_HEADER} header")


def require(role: str):
    """One dependency that authenticates and checks the role (one thread hop, one query)."""
    need = ROLES.index(role)

    def check(request: Request, session: SessionDep,
              _bearer: Annotated[HTTPAuthorizationCredentials | None, Depends(bearer_scheme)],
              _cookie: Annotated[str | None, Depends(cookie_scheme)]) -> User:
        user = _authenticate(request, session)
        if ROLES.index(user.role) < need:
            raise AppError(f"role {role} required (this token's user {user.name!r} is {user.role})", 403)
        return user

    return check


Viewer = Annotated[User, Depends(require("viewer"))]
Annotator = Annotated[User, Depends(require("annotator"))]
Admin = Annotated[User, Depends(require("admin"))]
