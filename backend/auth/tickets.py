"""Viewer tickets: how the viser viewer knows who is asking, with the API's tokens and roles.

The viewer is a separate process on its own port, and a browser's websocket cannot carry an
``Authorization`` header, so the dashboard never hands the viewer its API token. Instead the trial page
asks the API for a short-lived ticket (``POST /api/v1/trials/{id}/viewer-ticket``, any role that may read
trials) and puts it in the websocket URL. A ticket names the API token it was issued to, the trial, and
an expiry, signed with HMAC-SHA256 under a secret that the API and the viewer share. The viewer checks the
signature and the expiry when a client connects, and (in the database) that the token is still live and
its user still may read, before it sends that client anything of a trial; every later load re-checks the
token, so a revoked token stops working in the viewer too.

The secret: ``FARDP_VIEWER_SECRET``, or else a random one in ``<artifact root>/.viewer-secret`` (mode 600),
created by whichever process needs it first (the artifact store is shared by API and viewer).
"""
from __future__ import annotations

import hashlib
import hmac
import os
import secrets
import time
from dataclasses import dataclass
from pathlib import Path

from sqlalchemy import select

VERSION = "v1"


@dataclass(frozen=True)
class Grant:
    token_id: int
    trial_id: int
    user: str
    role: str


def secret(settings) -> bytes:
    if settings.viewer_secret:
        return settings.viewer_secret.encode()
    path = Path(settings.resolved_artifact_root) / ".viewer-secret"
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        except FileExistsError:
            pass  # another process made it first
        else:
            with os.fdopen(fd, "w") as f:
                f.write(secrets.token_urlsafe(32))
    for _ in range(50):  # the other process may be between creating and writing it
        value = path.read_text().strip()
        if value:
            return value.encode()
        time.sleep(0.02)
    raise RuntimeError(f"{path} is empty")


def _sign(key: bytes, payload: str) -> str:
    return hmac.new(key, payload.encode(), hashlib.sha256).hexdigest()


def issue(settings, token_id: int, trial_id: int, now: float | None = None) -> tuple[str, int]:
    """(ticket, expiry as a unix time)."""
    expires = int((now or time.time()) + settings.viewer_ticket_ttl_s)
    payload = f"{VERSION}.{token_id}.{trial_id}.{expires}"
    return f"{payload}.{_sign(secret(settings), payload)}", expires


class TicketChecker:
    """What the viewer runs on connect (``check``) and before every load (``still_valid``)."""

    def __init__(self, settings, session_factory):
        self.settings = settings
        self.session_factory = session_factory

    def check(self, ticket: str | None, now: float | None = None) -> tuple[Grant | None, str]:
        """The grant, or None and why not (shown to the client; says nothing about any trial)."""
        if not ticket:
            return None, "no ticket: open the viewer from a trial page of the dashboard (it passes one)"
        parts = ticket.split(".")
        if len(parts) != 5 or parts[0] != VERSION or not all(p.isdigit() for p in parts[1:4]):
            return None, "malformed ticket"
        payload, sig = ".".join(parts[:4]), parts[4]
        if not hmac.compare_digest(_sign(secret(self.settings), payload), sig):
            return None, "invalid ticket"
        token_id, trial_id, expires = (int(p) for p in parts[1:4])
        if expires < (now or time.time()):
            return None, "ticket expired: reload the trial page"
        return self._live(token_id, trial_id)

    def still_valid(self, grant: Grant) -> bool:
        return self._live(grant.token_id, grant.trial_id)[0] is not None

    def _live(self, token_id: int, trial_id: int) -> tuple[Grant | None, str]:
        from backend.auth.models import ROLES, ApiToken, User

        with self.session_factory() as s:
            row = s.execute(select(User.name, User.role).join(ApiToken, ApiToken.user_id == User.id)
                            .where(ApiToken.id == token_id, ApiToken.revoked_at.is_(None))).first()
        if row is None:
            return None, "the API token behind this ticket was revoked"
        if row.role not in ROLES:
            return None, "this user may not read trials"
        return Grant(token_id, trial_id, row.name, row.role), ""
