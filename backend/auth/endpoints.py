from __future__ import annotations

from fastapi import APIRouter

from backend.bounds import PathId
from backend.auth import service
from backend.auth.schemas import IssuedToken, TokenCreate, TokenOut, UserCreate, UserOut
from backend.deps import Admin, SessionDep, Viewer

router = APIRouter(tags=["auth"])


@router.get("/me", response_model=UserOut)
def me(user: Viewer):
    return user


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


@router.delete("/tokens/{token_id}", response_model=TokenOut)
def revoke_token(token_id: PathId, session: SessionDep, user: Viewer):
    return service.revoke_token(session, token_id, user)
