"""The gate in front of every request, as plain ASGI middleware (it runs before FastAPI reads a byte of
the body):

- a NUL byte in the path or query string is a 422 (PostgreSQL text cannot hold one);
- a request that carries a body must carry a valid token first: without one it is a 401 and its body is
  never read, so an anonymous client cannot make the API buffer and parse megabytes;
- bodies above the limit get 413, whether or not the client sent Content-Length.
"""
from __future__ import annotations

import json
from urllib.parse import unquote_to_bytes

from starlette.concurrency import run_in_threadpool

BODY_METHODS = ("POST", "PUT", "PATCH")


class BodySizeLimit:
    def __init__(self, app, max_bytes: int, session_factory=None, prefix: str = "/api/v1", settings=None):
        self.app = app
        self.settings = settings  # signs the session cookie
        self.max_bytes = max_bytes
        self.session_factory = session_factory
        self.prefix = prefix

    def _token_ok(self, token: str | None, cookie: str | None) -> bool:
        from backend.auth import session as web_session
        from backend.auth.service import user_for_token

        with self.session_factory() as s:
            if token:
                return user_for_token(s, token) is not None
            return web_session.lookup(s, self.settings, cookie) is not None

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        if "\x00" in scope.get("path", "") or b"\x00" in unquote_to_bytes(scope.get("query_string", b"")):
            return await self._error(send, 422, "a NUL byte (\\x00) in the URL is not allowed", "query")
        if scope["method"] not in BODY_METHODS:
            return await self.app(scope, receive, send)
        headers = dict(scope.get("headers") or [])
        if self.session_factory is not None and scope.get("path", "").startswith(self.prefix + "/"):
            token = _token(headers, scope.get("query_string", b""))
            cookie = None if token else _session_cookie(headers)
            if not token and not cookie:
                return await self._error(send, 401, "missing API token (Authorization: Bearer <token>)")
            if not await run_in_threadpool(self._token_ok, token, cookie):
                return await self._error(send, 401, "invalid or revoked API token")
        length = headers.get(b"content-length")
        if length is not None and length.isdigit():
            if int(length) > self.max_bytes:
                return await self._reject(send, int(length))
            return await self.app(scope, receive, send)
        # No Content-Length (chunked): buffer up to the limit, then hand the body on. Raising from
        # inside receive() would surface as a 400 "error parsing the body" instead of a 413.
        chunks, size = [], 0
        while True:
            message = await receive()
            if message["type"] != "http.request":
                return  # client went away
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > self.max_bytes:
                return await self._reject(send, size)
            chunks.append(chunk)
            if not message.get("more_body"):
                break
        body, replayed = b"".join(chunks), False

        async def replay():
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        await self.app(scope, replay, send)

    async def _reject(self, send, size: int):
        await self._error(send, 413, f"body: request body of {size} bytes or more exceeds the limit of "
                                     f"{self.max_bytes} bytes", "body")

    async def _error(self, send, status: int, detail: str, field: str | None = None):
        payload = {"detail": detail}
        if field:
            payload["field"] = field
        body = json.dumps(payload).encode()
        await send({"type": "http.response.start", "status": status,
                    "headers": [(b"content-type", b"application/json"),
                                (b"content-length", str(len(body)).encode())]})
        await send({"type": "http.response.body", "body": body})


def _token(headers: dict, query_string: bytes) -> str | None:
    """The same places as ``deps.token_from``: the Authorization header, ``?token=``."""
    from urllib.parse import parse_qs

    auth = headers.get(b"authorization", b"").decode("latin-1")
    if auth.lower().startswith("bearer "):
        return auth[7:].strip() or None
    q = parse_qs(query_string.decode("latin-1")).get("token")
    return q[0] if q and q[0] else None


def _session_cookie(headers: dict) -> str | None:
    """The dashboard's session cookie (``backend.auth.session``), the way in after a token."""
    from http.cookies import SimpleCookie

    from backend.auth.session import COOKIE

    cookie = SimpleCookie()
    try:
        cookie.load(headers.get(b"cookie", b"").decode("latin-1"))
    except Exception:  # noqa: BLE001 - a malformed cookie header is no session
        return None
    return cookie[COOKIE].value if COOKIE in cookie else None
