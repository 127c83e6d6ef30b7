"""Issue 23, security: presets cannot name server files, ``fardp-lab token`` does not hand out a role it
was not asked for, a revoked token's open /events stream closes, and an anonymous body is never read."""
from __future__ import annotations

import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
import pytest

from lab_helpers import Lab

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def lab(db_url, tmp_path):
    return Lab(db_url, tmp_path, events_poll_s=0.05, events_auth_recheck_s=0.2)


# -- 2. presets -----------------------------------------------------------------------------------------
SECRET = "db_password: hunter2-not-for-you\n"


@pytest.mark.parametrize("kind", ["absolute", "relative", "empty", "blank"])
def test_a_preset_cannot_name_a_file_on_the_server(lab, tmp_path, kind):
    secret = tmp_path / "secret.yaml"
    secret.write_text(SECRET)
    preset = {"absolute": str(secret), "relative": os.path.relpath(secret, ROOT), "empty": "", "blank": "  "}[kind]
    r = lab.get("/meta/config", params={"preset": preset})
    assert r.status_code == 422, r.text
    assert r.json()["field"] == "preset" and "hunter2" not in r.text and "db_password" not in r.text
    r = lab.post("/jobs", {"task": "dual_button_press", "preset": preset, "stages": ["demos"]})
    assert r.status_code == 422, r.text
    assert r.json()["field"] == "preset" and "hunter2" not in r.text and "db_password" not in r.text
    assert lab.get("/jobs").json()["total"] == 0


def test_a_preset_under_an_allowed_folder_is_accepted(db_url, tmp_path):
    allowed = tmp_path / "presets"
    allowed.mkdir()
    (allowed / "mine.yaml").write_text((ROOT / "configs" / "tiny.yaml").read_text())
    (tmp_path / "outside.yaml").write_text((ROOT / "configs" / "tiny.yaml").read_text())
    lab = Lab(db_url, tmp_path, preset_dirs=str(allowed))
    assert lab.get("/meta/config", params={"preset": str(allowed / "mine.yaml")}).status_code == 200
    # a path that leaves the folder is refused even though the file exists and is a valid preset
    sneaky = str(allowed / ".." / "outside.yaml")
    assert lab.get("/meta/config", params={"preset": sneaky}).status_code == 422
    r = lab.post("/jobs", {"task": "dual_button_press", "preset": str(allowed / "mine.yaml"), "stages": ["demos"]})
    assert r.status_code == 201, r.text
    assert lab.get("/meta/config", params={"preset": "tiny"}).status_code == 200


# -- 3. fardp-lab token --role ----------------------------------------------------------------------------
def _token_cli(data_dir, *args):
    env = {k: v for k, v in os.environ.items() if not k.startswith("FARDP_")}
    env["PYTHONPATH"] = str(ROOT)
    return subprocess.run([sys.executable, "-m", "backend.cli", "token", *args, "--data-dir", str(data_dir)],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)


def _role_of(lab_dir, token):
    from backend.auth.service import user_for_token
    from backend.db import make_engine, make_session_factory

    engine = make_engine(f"sqlite:///{lab_dir / 'lab.sqlite'}")
    with make_session_factory(engine)() as s:
        role = user_for_token(s, token).role
    engine.dispose()
    return role


def test_token_role_of_an_existing_user_is_refused_unless_set_role(tmp_path):
    from backend.cli import prepare
    from backend.settings import Settings

    lab_dir = tmp_path / "lab"
    prepare(Settings(data_dir=lab_dir))  # migrations + the first admin, named "admin"
    out = _token_cli(lab_dir, "admin", "--role", "viewer")
    assert out.returncode != 0 and "fardp_" not in out.stdout, out.stdout
    assert "admin" in out.stderr and "--set-role" in out.stderr
    out = _token_cli(lab_dir, "alice", "--role", "annotator")  # a new user gets the role asked for
    assert out.returncode == 0 and "created user 'alice' with role annotator" in out.stderr
    assert _role_of(lab_dir, out.stdout.strip()) == "annotator"
    out = _token_cli(lab_dir, "alice")  # no --role: a token for the user as it is, and it says so
    assert out.returncode == 0 and "role annotator" in out.stderr
    out = _token_cli(lab_dir, "alice", "--role", "viewer", "--set-role")
    assert out.returncode == 0 and "from annotator to viewer" in out.stderr
    assert _role_of(lab_dir, out.stdout.strip()) == "viewer"


# -- 4. a revoked token's stream closes -------------------------------------------------------------------
def test_revoking_a_token_closes_its_open_event_stream(lab):
    r = lab.post("/users", {"name": "watcher", "role": "viewer"}, role="admin")
    token, token_id = r.json()["token"], r.json()["token_id"]
    closed, opened = {}, threading.Event()

    def revoke_once_open():
        # revoke only once the stream is open: a fixed sleep raced the stream's own start on a loaded machine
        assert opened.wait(20), "the event stream never opened"
        time.sleep(0.3)
        closed["revoked_at"] = time.monotonic()
        assert lab.client.delete(f"/api/v1/tokens/{token_id}", headers=lab.h("admin")).status_code == 200

    threading.Thread(target=revoke_once_open).start()
    start = time.monotonic()
    with lab.client.stream("GET", "/api/v1/events", params={"token": token, "timeout_s": 30}) as resp:
        assert resp.status_code == 200
        opened.set()
        text = "".join(resp.iter_text())
    ended = time.monotonic()
    assert ended - start < 10, "the stream outlived its revoked token"
    assert ended - closed["revoked_at"] < 5
    assert "event: error" in text and "revoked" in text
    # and a new stream with it is refused outright
    assert lab.client.get("/api/v1/events", params={"token": token, "timeout_s": 1}).status_code == 401


# -- 5. an anonymous body is not read ---------------------------------------------------------------------
def _rss_kb(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise AssertionError("no VmRSS")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _post_big(port: int, body: bytes, path: str = "/api/v1/trials/bulk", token: str | None = None) -> int:
    """Send the headers and as much of the body as the server takes; the status it answered."""
    head = (f"POST {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
            f"Content-Length: {len(body)}\r\n" + (f"Authorization: Bearer {token}\r\n" if token else "") + "\r\n")
    with socket.create_connection(("127.0.0.1", port), timeout=20) as s:
        s.sendall(head.encode())
        view = memoryview(body)
        try:
            for i in range(0, len(body), 1 << 20):
                s.sendall(view[i:i + (1 << 20)])
        except (BrokenPipeError, ConnectionResetError):
            pass  # the server answered and closed without reading the rest: what we want
        data = b""
        try:
            while b"\r\n" not in data:
                chunk = s.recv(4096)
                if not chunk:
                    break
                data += chunk
        except ConnectionResetError:
            pass
    return int(data.split()[1]) if data else 0


class _Api:
    """The API as its own process (uvicorn), so that the test's client threads do not share its GIL."""

    def __init__(self, tmp_path):
        from backend.cli import prepare
        from backend.settings import Settings

        lab_dir = tmp_path / "lab"
        self.token = prepare(Settings(data_dir=lab_dir))
        self.port = _free_port()
        self.url = f"http://127.0.0.1:{self.port}/api/v1"
        env = {k: v for k, v in os.environ.items() if not k.startswith("FARDP_")}
        env.update(PYTHONPATH=str(ROOT), FARDP_DATA_DIR=str(lab_dir))
        self.proc = subprocess.Popen([sys.executable, "-m", "uvicorn", "backend.asgi:app", "--port", str(self.port),
                                      "--log-level", "warning"], cwd=ROOT, env=env)

    def __enter__(self):
        deadline = time.monotonic() + 60
        while True:
            try:
                if httpx.get(f"{self.url}/health").status_code == 200:
                    return self
            except httpx.HTTPError:
                pass
            assert time.monotonic() < deadline, "API did not start"
            time.sleep(0.2)

    def __exit__(self, *exc):
        self.proc.terminate()
        self.proc.wait(20)


@pytest.mark.slow
def test_a_big_unauthenticated_body_does_not_grow_memory(tmp_path):
    with _Api(tmp_path) as api:
        port, token, proc = api.port, api.token, api.proc
        body = b'{"trials": [' + b'{"uid": "x", "values": [' + b"1.0," * (57 * 1024 * 1024 // 4) + b"1]}]}"
        assert _post_big(port, b"{}", token="wrong") == 401  # warm up: imports, first DB connection
        before = _rss_kb(proc.pid)
        results = []
        threads = [threading.Thread(target=lambda t=tok: results.append(_post_big(port, body, token=t)))
                   for tok in (None, None, "wrong", "fardp_guess")]
        t0 = time.monotonic()
        for t in threads:
            t.start()
        # meanwhile an authenticated request is answered promptly
        r = httpx.get(f"http://127.0.0.1:{port}/api/v1/me", headers={"Authorization": f"Bearer {token}"}, timeout=10)
        latency = time.monotonic() - t0
        for t in threads:
            t.join(60)
        grown_mb = (_rss_kb(proc.pid) - before) / 1024
        assert results == [401] * 4
        assert r.status_code == 200 and latency < 1.0, latency
        assert grown_mb < 5, f"the API grew by {grown_mb:.1f} MB for four anonymous 57 MB bodies"


def _big_trial(samples: int) -> tuple[bytes, float]:
    """A valid trial whose one trace is ``samples`` floats as a JSON list (the slow encoding to parse), and
    how long decoding and validating it takes here: what the API's event loop would be busy with."""
    import json

    import numpy as np

    from backend.trials.schemas import TrialIn

    values = np.random.default_rng(0).standard_normal(samples).tolist()
    body = json.dumps({"uid": "bigtrial0001", "task": "dual_button_press", "method": "fardp", "outcome": "success",
                       "traces": [{"channel": "force_z", "values": values, "rate_hz": 1000.0}]}).encode()
    t0 = time.perf_counter()
    TrialIn.model_validate(json.loads(body))
    return body, time.perf_counter() - t0


@pytest.mark.slow
def test_a_big_authenticated_body_is_parsed_off_the_event_loop(tmp_path):
    """Point 5, second half: while a 40 MB trial is decoded and validated, other requests are answered."""
    body, parse_s = _big_trial(2_200_000)
    assert len(body) > 35e6 and parse_s > 0.3, (len(body), parse_s)  # else the test would show nothing
    with _Api(tmp_path) as api:
        auth = {"Authorization": f"Bearer {api.token}"}
        with httpx.Client(headers=auth, timeout=60) as c:
            assert c.get(f"{api.url}/me").status_code == 200  # warm up: imports, first DB connection
        upload: dict = {}

        def send():
            t0 = time.monotonic()
            upload["status"] = httpx.post(f"{api.url}/trials", content=body, timeout=120,
                                          headers={**auth, "Content-Type": "application/json"}).status_code
            upload["s"] = time.monotonic() - t0

        sender = threading.Thread(target=send)
        latencies = []
        with httpx.Client(headers=auth, timeout=60) as c:
            sender.start()
            while sender.is_alive():
                t0 = time.monotonic()
                assert c.get(f"{api.url}/health").status_code == 200
                latencies.append(time.monotonic() - t0)
                time.sleep(0.01)
        sender.join()
        assert upload["status"] == 201, upload
        worst = max(latencies)
        print(f"parse {parse_s:.2f} s here, upload {upload['s']:.2f} s, {len(latencies)} health checks meanwhile, "
              f"the slowest {worst:.3f} s")
        # Bounded by the upload's own time, measured in the same run, not by parse_s: parse_s is timed in this
        # process with the C decoder, and on a quiet machine it fell to 0.59 s while the loop's floor of
        # unrelated work stayed at 0.24 s (CI, stop 34). Measured here with the parse put back on the loop:
        # the slowest check waits 0.67 of the upload (2.5 of 3.75 s); off the loop it waits 0.07-0.11.
        assert worst < upload["s"] / 3, (worst, parse_s, upload)


def test_a_body_parsed_off_the_loop_keeps_its_schema_and_its_422s(lab):
    """The trial routes read their bodies themselves (backend/bodies.py): the spec still documents them, and
    bad bodies are 422s in the documented form, naming the field as FastAPI's own validation does."""
    from lab_helpers import trial

    spec = lab.client.get("/api/v1/openapi.json").json()
    for path, model in (("/api/v1/trials", "TrialIn"), ("/api/v1/trials/bulk", "TrialBulkIn")):
        body = spec["paths"][path]["post"]["requestBody"]
        assert body["required"] and body["content"]["application/json"]["schema"] == {
            "$ref": f"#/components/schemas/{model}"}
    assert spec["components"]["schemas"]["TrialIn"]["properties"]["traces"]["items"] == {
        "$ref": "#/components/schemas/TraceIn"}
    bad = trial()
    bad["traces"][0]["rate_hz"] = -1.0
    r = lab.post("/trials", bad)
    assert r.status_code == 422 and r.json()["field"] == "body.traces.0.rate_hz", r.text
    assert r.json()["detail"].startswith("traces[0].rate_hz: must be "), r.text
    r = lab.post("/trials/bulk", {"trials": [trial(), {**trial(), "uid": "x"}]})
    assert r.status_code == 422 and r.json()["field"] == "body.trials.1.uid", r.text
    headers = {"Authorization": f"Bearer {lab.tokens['admin']}"}
    for content, ctype, field in ((b'{"uid": ', "application/json", "body.8"), (b"", "application/json", "body"),
                                  (b"uid=x", "application/x-www-form-urlencoded", "body")):
        r = lab.client.post("/api/v1/trials", content=content, headers={**headers, "Content-Type": ctype})
        assert r.status_code == 422 and r.json()["field"] == field, (content, r.text)
        assert isinstance(r.json()["errors"], list)
