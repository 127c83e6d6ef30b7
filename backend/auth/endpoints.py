from __future__ import annotations

from datetime import datetime, timezone

from fastapi import APIRouter, Request, Response

from backend.bounds import PathId
from backend.auth import service
from backend.auth import session as web_session
from backend.auth.schemas import IssuedToken, RoleChange, SessionOut, TokenCreate, TokenOut, UserCreate, UserOut
from backend.auth.deps import Admin, Viewer
from backend.deps import SessionDep, SettingsDep

router = APIRouter(tags=["auth"])


@router.get("/me", response_model=UserOut)
def me(user: Viewer):
    return user


@router.post("/session", response_model=SessionOut)
def start_session(request: Request, response: Response, session: SessionDep, settings: SettingsDep, user: Viewer):
    """Set the dashboard's session cookie for this token (``HttpOnly``, ``SameSite=Strict``, path ``/api/v1``),
    so that links the browser opens itself (JSON twins, CSV downloads) are authenticated. The cookie carries a
    random session id the server keeps (a live cookie of the same token is renewed, not replaced); the session ends
    with the token, or at sign-out. Returns the signed-in user."""
    sid = web_session.start(session, settings, request.state.token_id, request.cookies.get(web_session.COOKIE))
    expires = web_session.set_cookie(response, settings, sid, request.url.scheme == "https")
    return SessionOut(user=UserOut.model_validate(user), expires_at=datetime.fromtimestamp(expires, timezone.utc))


@router.delete("/session", status_code=204, response_class=Response)
def end_session(request: Request, session: SessionDep, settings: SettingsDep):
    """Sign out: the session the cookie names is revoked on the server (a copy of the cookie then authenticates
    nothing) and the cookie is cleared. Needs no token: the cookie is the credential it ends."""
    web_session.end(session, settings, request.cookies.get(web_session.COOKIE))
    response = Response(status_code=204)
    web_session.clear_cookie(response, request.url.scheme == "https")
    return response


@router.get("/users", response_model=list[UserOut])
def list_users(session: SessionDep, _: Admin):
    return service.list_users(session)


@router.post("/users", response_model=IssuedToken, status_code=201)
def create_user(body: UserCreate, session: SessionDep, _: Admin):
    user = service.create_user(session, body.name, body.role)
    row, token = service.issue_token(session, user, "created with user")
    return IssuedToken(user=UserOut.model_validate(user), token_id=row.id, token=token)


@router.post("/users/{user_id}/tokens", response_model=IssuedToken, status_code=201)
def issue_token(user_id: PathId, body: TokenCreate, session: SessionDep, _: Admin):
    user = service.get_user(session, user_id)
    row, token = service.issue_token(session, user, body.label)
    return IssuedToken(user=UserOut.model_validate(user), token_id=row.id, token=token)


@router.patch("/users/{user_id}", response_model=UserOut)
def change_role(user_id: PathId, body: RoleChange, session: SessionDep, _: Admin):
    """Change a user's role (its tokens change with it), as ``fardp-lab token NAME --role R --set-role`` does; the
    last admin keeps its role (409)."""
    user = service.get_user(session, user_id)
    service.set_role(session, user, body.role)
    return user


@router.get("/users/{user_id}/tokens", response_model=list[TokenOut])
def list_tokens(user_id: PathId, session: SessionDep, _: Admin):
    """A user's tokens, revoked ones too (prefix and label tell them apart; the token itself is never stored)."""
    return service.list_tokens(session, user_id)


@router.delete("/tokens/{token_id}", response_model=TokenOut)
def revoke_token(token_id: PathId, session: SessionDep, user: Viewer):
    return service.revoke_token(session, token_id, user)
