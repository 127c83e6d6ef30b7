"""Issue 22: the dashboard's session cookie. Set at sign-in, HttpOnly and SameSite=Strict, it names a
server-side session (never the token), ends when the token is revoked or at sign-out (issue 43: for every copy
of the cookie), and a cookie-only unsafe request needs the CSRF header."""
from __future__ import annotations

import pytest

from backend.auth import session as web_session
from lab_helpers import Lab


@pytest.fixture
def lab(sqlite_url, tmp_path):
    return Lab(sqlite_url, tmp_path)


def _sign_in(lab, role="annotator") -> str:
    r = lab.client.post("/api/v1/session", headers=lab.h(role))
    assert r.status_code == 200, r.text
    assert r.json()["user"]["role"] == role
    header = r.headers["set-cookie"]
    attrs = {a.strip().split("=")[0].lower(): a.strip() for a in header.split(";")}
    assert "httponly" in attrs and attrs["samesite"].lower() == "samesite=strict" and attrs["path"] == "Path=/api/v1"
    value = lab.client.cookies.get(web_session.COOKIE)
    assert value and lab.tokens[role] not in value  # the cookie names the token, it never carries it
    return value


def test_the_cookie_alone_reads_the_api(lab):
    _sign_in(lab, "viewer")
    r = lab.client.get("/api/v1/me")  # no Authorization header: the client's cookie jar only
    assert r.status_code == 200 and r.json()["name"] == "viewer-user"
    assert lab.client.get("/api/v1/users").status_code == 403  # the cookie carries the role, no more


def test_cookie_only_unsafe_requests_need_the_csrf_header(lab):
    _sign_in(lab, "annotator")
    r = lab.client.post("/api/v1/experiments", json={"name": "from a form elsewhere"})
    assert r.status_code == 403 and web_session.CSRF_HEADER in r.json()["detail"]
    r = lab.client.post("/api/v1/experiments", json={"name": "from the dashboard"},
                        headers={web_session.CSRF_HEADER: "1"})
    assert r.status_code == 201, r.text


def test_revoking_the_token_ends_its_session(lab):
    _sign_in(lab, "viewer")
    me = lab.client.get("/api/v1/me")
    assert me.status_code == 200
    with lab.app.state.session_factory() as s:
        from backend.auth.models import ApiToken

        token_id = s.query(ApiToken).filter(ApiToken.user_id == me.json()["id"]).one().id
    assert lab.client.delete(f"/api/v1/tokens/{token_id}", headers=lab.h("admin")).status_code == 200
    r = lab.client.get("/api/v1/me")
    assert r.status_code == 401 and "session" in r.json()["detail"]


def test_forged_expired_and_cleared_cookies_do_not_authenticate(lab):
    value = _sign_in(lab, "admin")
    version, sid, expires, sig = value.split(".")
    lab.client.cookies.clear()
    forged = f"{version}.{sid}x.{expires}.{sig}"  # another session id under the same signature
    assert lab.client.get("/api/v1/me", cookies={web_session.COOKIE: forged}).status_code == 401
    old, _ = web_session.issue(lab.settings, sid, now=1_000_000.0)  # expired decades ago
    assert lab.client.get("/api/v1/me", cookies={web_session.COOKIE: old}).status_code == 401
    # the old raw-token cookie is gone: a cookie holding the token itself authenticates nothing
    assert lab.client.get("/api/v1/me", cookies={"fardp_token": lab.tokens["admin"]}).status_code == 401
    _sign_in(lab, "admin")
    r = lab.client.delete("/api/v1/session")
    assert r.status_code == 204
    assert lab.client.cookies.get(web_session.COOKIE) is None
    assert lab.client.get("/api/v1/me").status_code == 401


def test_the_body_gate_accepts_the_cookie(lab):
    """The size gate in front of the API reads no body without a credential; the session cookie is one."""
    _sign_in(lab, "annotator")
    r = lab.client.post("/api/v1/experiments", json={"name": "gate"}, headers={web_session.CSRF_HEADER: "1"})
    assert r.status_code == 201
    lab.client.cookies.clear()
    r = lab.client.post("/api/v1/experiments", json={"name": "gate 2"}, headers={web_session.CSRF_HEADER: "1"},
                        cookies={web_session.COOKIE: "s1.1.99999999999.bad"})
    assert r.status_code == 401


def test_signing_out_ends_the_session_for_a_copied_cookie_too(lab):
    """Issue 43: DELETE /session revokes the session on the server; before, it only cleared the cookie, and a
    copy of it kept working for the cookie's 7 days."""
    copied = _sign_in(lab, "annotator")
    assert lab.client.get("/api/v1/me", cookies={web_session.COOKIE: copied}).status_code == 200
    assert lab.client.delete("/api/v1/session").status_code == 204
    lab.client.cookies.clear()
    r = lab.client.get("/api/v1/me", cookies={web_session.COOKIE: copied})
    assert r.status_code == 401 and "session" in r.json()["detail"]
    # the body gate refuses it too, before reading a byte
    r = lab.client.post("/api/v1/experiments", json={"name": "after sign-out"},
                        headers={web_session.CSRF_HEADER: "1"}, cookies={web_session.COOKIE: copied})
    assert r.status_code == 401
    # signing in again makes a new session; the old copy stays dead
    fresh = _sign_in(lab, "annotator")
    assert fresh.split(".")[1] != copied.split(".")[1]
    lab.client.cookies.clear()
    assert lab.client.get("/api/v1/me", cookies={web_session.COOKIE: fresh}).status_code == 200
    assert lab.client.get("/api/v1/me", cookies={web_session.COOKIE: copied}).status_code == 401


def test_each_browser_is_its_own_session_and_a_page_load_renews_it(lab):
    first = _sign_in(lab, "viewer")
    again = _sign_in(lab, "viewer")  # the next page of the same browser: the same session, renewed
    assert again.split(".")[1] == first.split(".")[1]
    lab.client.cookies.clear()
    other = _sign_in(lab, "viewer")  # another browser with the same token
    assert other.split(".")[1] != first.split(".")[1]
    lab.client.cookies.clear()
    assert lab.client.delete("/api/v1/session", cookies={web_session.COOKIE: other}).status_code == 204
    lab.client.cookies.clear()
    assert lab.client.get("/api/v1/me", cookies={web_session.COOKIE: other}).status_code == 401
    assert lab.client.get("/api/v1/me", cookies={web_session.COOKIE: first}).status_code == 200  # untouched
    from backend.auth.models import WebSession

    with lab.app.state.session_factory() as s:
        assert s.query(WebSession).count() == 2  # page loads do not pile up rows


def test_revoking_the_token_revokes_its_sessions_rows(lab):
    value = _sign_in(lab, "viewer")
    from backend.auth.models import ApiToken, WebSession

    with lab.app.state.session_factory() as s:
        token_id = s.query(WebSession).one().token_id
        assert s.get(ApiToken, token_id).revoked_at is None
    assert lab.client.delete(f"/api/v1/tokens/{token_id}", headers=lab.h("admin")).status_code == 200
    with lab.app.state.session_factory() as s:
        assert s.query(WebSession).one().revoked_at is not None
    lab.client.cookies.clear()
    assert lab.client.get("/api/v1/me", cookies={web_session.COOKIE: value}).status_code == 401


def test_signing_out_closes_an_event_stream_the_cookie_opened(lab):
    import threading
    import time

    value = _sign_in(lab, "viewer")
    lab.client.cookies.clear()
    opened, signed_out = threading.Event(), {}

    def sign_out_once_open():
        assert opened.wait(20), "the event stream never opened"
        time.sleep(0.3)
        signed_out["at"] = time.monotonic()
        r = lab.client.delete("/api/v1/session", cookies={web_session.COOKIE: value})
        assert r.status_code == 204

    threading.Thread(target=sign_out_once_open).start()
    with lab.client.stream("GET", "/api/v1/events", params={"timeout_s": 30},
                           cookies={web_session.COOKIE: value}) as resp:
        assert resp.status_code == 200
        opened.set()
        text = "".join(resp.iter_text())
    assert time.monotonic() - signed_out["at"] < 5, "the stream outlived its session"
    assert "event: error" in text
