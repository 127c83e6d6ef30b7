"""Request dependencies for who is asking: the bearer token (or the session cookie) and the role an endpoint
needs (``Viewer``, ``Annotator``, ``Admin``)."""
from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request
from fastapi.security import APIKeyCookie, HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy.orm import Session

from backend.auth import service as auth_service
from backend.auth import session as web_session
from backend.auth.models import ROLES, User
from backend.deps import SessionDep
from backend.errors import AppError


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
    found = web_session.lookup(session, request.app.state.settings, cookie)
    if found is None:
        raise AppError("expired, signed-out or revoked session: sign in again", 401)
    user, token_id = found
    if request.method not in web_session.SAFE_METHODS and not request.headers.get(web_session.CSRF_HEADER):
        raise AppError(f"a request authenticated by the session cookie must send the {web_session.CSRF_HEADER} "
                       f"header to {request.method} (or use Authorization: Bearer)", 403)
    request.state.token_id = token_id
    request.state.session_cookie = cookie  # a long-lived stream re-checks the session, not only its token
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
