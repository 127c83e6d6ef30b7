from __future__ import annotations

import hashlib
import secrets

from sqlalchemy import func, select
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


def set_role(session: Session, user: User, role: str) -> str:
    """Change a user's role (its existing tokens change with it), asked for explicitly: ``fardp-lab token NAME --role
    R --set-role`` and the dashboard's users page both come here. The last admin keeps its role, so that someone can
    still manage users. Returns what was done, in words."""
    if role not in ROLES:
        raise AppError(f"role: {role!r} is not one of {list(ROLES)}", 422, "role")
    if role == user.role:
        return f"user {user.name!r} already has role {role}"
    if user.role == "admin":
        others = session.scalar(select(func.count()).select_from(User).where(User.role == "admin", User.id != user.id))
        if not others:
            raise AppError(f"role: {user.name!r} is the only admin; make another user admin first", 409, "role")
    said = f"changed the role of user {user.name!r} from {user.role} to {role}"
    user.role = role
    session.flush()
    return said


def token_for_name(session: Session, name: str, role: str | None, change_role: bool) -> tuple[User, str, str]:
    """A fresh token for the user called ``name``, created with ``role`` (default viewer) if new. An existing
    user's role is never changed as a side effect: a different ``role`` is refused (409) unless ``change_role``.
    Returns (user, what was done in words, the plaintext token)."""
    user = session.scalar(select(User).where(User.name == name))
    if user is None:
        user = create_user(session, name, role or "viewer")
        said = f"created user {user.name!r} with role {user.role}"
    elif role and role != user.role:
        if not change_role:
            raise AppError(f"role: user {user.name!r} exists with role {user.role}, not {role}; no token issued",
                           409, "role", extra={"current_role": user.role})
        said = set_role(session, user, role)
    else:
        said = f"existing user {user.name!r}, role {user.role}"
    _, token = issue_token(session, user, "fardp-lab token")
    return user, said, token


def list_tokens(session: Session, user_id: int) -> list[ApiToken]:
    get_user(session, user_id)
    return list(session.scalars(select(ApiToken).where(ApiToken.user_id == user_id).order_by(ApiToken.id)))


def ensure_admin(session: Session, name: str = "admin") -> str | None:
    """First start: create an admin and return its token; None if any admin exists."""
    if session.scalar(select(User).where(User.role == "admin")) is not None:
        return None
    user = session.scalar(select(User).where(User.name == name)) or create_user(session, name, "admin")
    user.role = "admin"
    _, token = issue_token(session, user, "first start")
    return token
