"""The dashboard's session cookie: what lets a link the browser opens itself (a page's JSON twin, a CSV
download) reach the API, which a token in the page's storage cannot do.

The cookie is ``fardp_session``: ``s2.<session id>.<expiry>.<HMAC-SHA256>``, signed with the secret the API
and the viewer share (``backend.auth.tickets.secret``). The session id is 256 random bits; the server keeps its
SHA-256 in ``web_sessions`` with the API token it was issued for (the cookie never holds the token). Every
request looks the session and its token up, so signing out (``DELETE /session``, which revokes the row) ends
it for every copy of the cookie, and revoking the token ends all of its sessions at once.
``HttpOnly`` (page scripts cannot read it), ``SameSite=Strict`` (another site's page never sends it), path
``/api/v1``. A cookie-authenticated unsafe request (POST/PUT/PATCH/DELETE) must also carry ``X-Fardp-CSRF``:
a cross-site form cannot set a header, and a cross-site script cannot without a CORS preflight, which the API
never grants. The dashboard's own calls send the bearer token and need none of this.
"""
from __future__ import annotations

import hashlib
import hmac
import secrets
import time
from datetime import timedelta

from sqlalchemy import delete, select, update
from sqlalchemy.orm import Session

from backend.auth.models import ApiToken, User, WebSession
from backend.db import utcnow

COOKIE = "fardp_session"
COOKIE_PATH = "/api/v1"
CSRF_HEADER = "x-fardp-csrf"
SAFE_METHODS = ("GET", "HEAD", "OPTIONS")
VERSION = "s2"  # a viewer ticket (v1, five parts) can never pass for a session; s1 (naming the token) is gone


def _sign(key: bytes, payload: str) -> str:
    return hmac.new(key, f"session:{payload}".encode(), hashlib.sha256).hexdigest()


def _key(settings) -> bytes:
    from backend.auth.tickets import secret

    return secret(settings)


def issue(settings, sid: str, now: float | None = None) -> tuple[str, int]:
    """(cookie value, expiry as a unix time) for session id ``sid``."""
    expires = int((now or time.time()) + settings.session_ttl_s)
    payload = f"{VERSION}.{sid}.{expires}"
    return f"{payload}.{_sign(_key(settings), payload)}", expires


def session_id(settings, value: str | None, now: float | None = None) -> str | None:
    """The session id a cookie carries, or None when it is malformed, forged or expired."""
    parts = (value or "").split(".")
    if len(parts) != 4 or parts[0] != VERSION or not parts[1] or not parts[2].isdigit() or len(parts[1]) > 100:
        return None
    payload = ".".join(parts[:3])
    if not hmac.compare_digest(_sign(_key(settings), payload), parts[3]):
        return None
    if int(parts[2]) < (now or time.time()):
        return None
    return parts[1]


def _hash(sid: str) -> str:
    return hashlib.sha256(sid.encode()).hexdigest()


def lookup(db: Session, settings, value: str | None) -> tuple[User, int] | None:
    """(user, token id) of a cookie whose session is live (not signed out, not expired) and whose token is live."""
    sid = session_id(settings, value)
    if sid is None:
        return None
    row = db.execute(select(User, ApiToken.id).join(ApiToken, ApiToken.user_id == User.id)
                     .join(WebSession, WebSession.token_id == ApiToken.id)
                     .where(WebSession.sid_hash == _hash(sid), WebSession.revoked_at.is_(None),
                            WebSession.expires_at > utcnow(), ApiToken.revoked_at.is_(None))).first()
    return (row[0], row[1]) if row else None


def start(db: Session, settings, token_id_: int, current: str | None) -> str:
    """The session id for a sign-in with token ``token_id_``: the browser's current session when its cookie is
    live and of the same token (renewed), else a new one. Sessions expired a TTL ago are deleted meanwhile."""
    now = utcnow()
    expires = now + timedelta(seconds=settings.session_ttl_s)
    sid = session_id(settings, current)
    if sid is not None:
        renewed = db.execute(update(WebSession).where(
            WebSession.sid_hash == _hash(sid), WebSession.token_id == token_id_, WebSession.revoked_at.is_(None),
            WebSession.expires_at > now).values(expires_at=expires))
        if renewed.rowcount:
            return sid
    db.execute(delete(WebSession).where(WebSession.expires_at < now - timedelta(seconds=settings.session_ttl_s)))
    sid = secrets.token_urlsafe(32)  # no "." in it: the cookie's separator
    db.add(WebSession(sid_hash=_hash(sid), token_id=token_id_, created_at=now, expires_at=expires))
    db.flush()
    return sid


def end(db: Session, settings, value: str | None) -> bool:
    """Revoke the session a cookie names (signing out); True when there was a live one."""
    sid = session_id(settings, value)
    if sid is None:
        return False
    done = db.execute(update(WebSession).where(WebSession.sid_hash == _hash(sid), WebSession.revoked_at.is_(None))
                      .values(revoked_at=utcnow()))
    return bool(done.rowcount)


def revoke_for_token(db: Session, token_id_: int) -> None:
    """Every session of a revoked token ends with it (the lookup checks the token too; this records it)."""
    db.execute(update(WebSession).where(WebSession.token_id == token_id_, WebSession.revoked_at.is_(None))
               .values(revoked_at=utcnow()))


def set_cookie(response, settings, sid: str, secure: bool) -> int:
    value, expires = issue(settings, sid)
    response.set_cookie(COOKIE, value, max_age=int(settings.session_ttl_s), path=COOKIE_PATH, httponly=True,
                        samesite="strict", secure=secure)
    return expires


def clear_cookie(response, secure: bool) -> None:
    response.delete_cookie(COOKIE, path=COOKIE_PATH, httponly=True, samesite="strict", secure=secure)
