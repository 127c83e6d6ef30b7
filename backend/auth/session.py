"""The dashboard's session cookie: what lets a link the browser opens itself (a page's JSON twin, a CSV
download) reach the API, which a token in the page's storage cannot do.

The cookie is ``fardp_session``: ``s1.<token id>.<expiry>.<HMAC-SHA256>``, signed with the secret the API
and the viewer share (``backend.auth.tickets.secret``). It names the API token it was issued for and never
holds the token itself; every request looks that token up, so revoking the token ends its sessions at once.
``HttpOnly`` (page scripts cannot read it), ``SameSite=Strict`` (another site's page never sends it), path
``/api/v1``. A cookie-authenticated unsafe request (POST/PUT/PATCH/DELETE) must also carry ``X-Fardp-CSRF``:
a cross-site form cannot set a header, and a cross-site script cannot without a CORS preflight, which the API
never grants. The dashboard's own calls send the bearer token and need none of this.
"""
from __future__ import annotations

import hashlib
import hmac
import time

COOKIE = "fardp_session"
COOKIE_PATH = "/api/v1"
CSRF_HEADER = "x-fardp-csrf"
SAFE_METHODS = ("GET", "HEAD", "OPTIONS")
VERSION = "s1"  # a viewer ticket (v1, five parts) can never pass for a session


def _sign(key: bytes, payload: str) -> str:
    return hmac.new(key, f"session:{payload}".encode(), hashlib.sha256).hexdigest()


def _key(settings) -> bytes:
    from backend.auth.tickets import secret

    return secret(settings)


def issue(settings, token_id: int, now: float | None = None) -> tuple[str, int]:
    """(cookie value, expiry as a unix time)."""
    expires = int((now or time.time()) + settings.session_ttl_s)
    payload = f"{VERSION}.{token_id}.{expires}"
    return f"{payload}.{_sign(_key(settings), payload)}", expires


def token_id(settings, value: str | None, now: float | None = None) -> int | None:
    """The API token id a cookie was issued for, or None when it is malformed, forged or expired."""
    parts = (value or "").split(".")
    if len(parts) != 4 or parts[0] != VERSION or not (parts[1].isdigit() and parts[2].isdigit()):
        return None
    payload = ".".join(parts[:3])
    if not hmac.compare_digest(_sign(_key(settings), payload), parts[3]):
        return None
    if int(parts[2]) < (now or time.time()):
        return None
    return int(parts[1])


def set_cookie(response, settings, token_id_: int, secure: bool) -> int:
    value, expires = issue(settings, token_id_)
    response.set_cookie(COOKIE, value, max_age=int(settings.session_ttl_s), path=COOKIE_PATH, httponly=True,
                        samesite="strict", secure=secure)
    return expires


def clear_cookie(response, secure: bool) -> None:
    response.delete_cookie(COOKIE, path=COOKIE_PATH, httponly=True, samesite="strict", secure=secure)
