from __future__ import annotations

import hashlib
import secrets

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.auth.models import ROLES, ApiToken, User
from backend.auth.session import revoke_for_token
from backend.db import utcnow
from backend.errors import AppError, get_or_404

TOKEN_PREFIX = "fardp_"


def hash_token(token: str) -> str:
    return hashlib.sha256(token.encode()).hexdigest()


def user_for_token(session: Session, token: str) -> User | None:
    """One indexed join per request: auth is on every call's critical path."""
    return session.scalar(select(User).join(ApiToken, ApiToken.user_id == User.id)
                          .where(ApiToken.token_hash == hash_token(token), ApiToken.revoked_at.is_(None)))


def live_token(session: Session, token: str) -> tuple[User, int] | None:
    """(user, token id) of a live token; the id names the credential (a viewer ticket, a session cookie)."""
    row = session.execute(select(User, ApiToken.id).join(ApiToken, ApiToken.user_id == User.id)
                          .where(ApiToken.token_hash == hash_token(token), ApiToken.revoked_at.is_(None))).first()
    return (row[0], row[1]) if row else None


def user_for_token_id(session: Session, token_id: int) -> User | None:
    """The user of a live token, by id (a session cookie names its token by id, never holds it)."""
    return session.scalar(select(User).join(ApiToken, ApiToken.user_id == User.id)
                          .where(ApiToken.id == token_id, ApiToken.revoked_at.is_(None)))


def token_row(session: Session, token: str) -> ApiToken | None:
    return session.scalar(select(ApiToken).where(ApiToken.token_hash == hash_token(token),
                                                 ApiToken.revoked_at.is_(None)))


def create_user(session: Session, name: str, role: str) -> User:
    if role not in ROLES:
        raise AppError(f"role: {role!r} is not one of {list(ROLES)}", 422, "role")
    if session.scalar(select(User).where(User.name == name)) is not None:
        raise AppError(f"name: a user named {name!r} already exists", 409, "name")
    user = User(name=name, role=role)
    session.add(user)
    session.flush()
    return user


def issue_token(session: Session, user: User, label: str = "") -> tuple[ApiToken, str]:
    """Returns the row and the plaintext token, which is shown once and never stored."""
    token = TOKEN_PREFIX + secrets.token_urlsafe(32)
    row = ApiToken(user_id=user.id, token_hash=hash_token(token), prefix=token[:12], label=label)
    session.add(row)
    session.flush()
    return row, token


def get_user(session: Session, user_id: int) -> User:
    return get_or_404(session, User, user_id, "user")


def list_users(session: Session) -> list[User]:
    return list(session.scalars(select(User).order_by(User.id)))


def revoke_token(session: Session, token_id: int, actor: User) -> ApiToken:
    row = get_or_404(session, ApiToken, token_id, "token")
    if actor.role != "admin" and row.user_id != actor.id:
        raise AppError("only an admin can revoke another user's token", 403)
    row.revoked_at = row.revoked_at or utcnow()
    revoke_for_token(session, row.id)  # the sessions it signed in end with it
    return row


def ensure_admin(session: Session, name: str = "admin") -> str | None:
    """First start: create an admin and return its token; None if any admin exists."""
    if session.scalar(select(User).where(User.role == "admin")) is not None:
        return None
    user = session.scalar(select(User).where(User.name == name)) or create_user(session, name, "admin")
    user.role = "admin"
    _, token = issue_token(session, user, "first start")
    return token
