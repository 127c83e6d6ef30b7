"""Issue 23, point 1: the viewer requires the API's tokens and roles. A websocket client without a valid
ticket (none, forged, expired, for another trial, or from a revoked token) receives no trial data: what it
is sent is compared byte for byte against the trial's title and task; with a ticket it gets the trial."""
from __future__ import annotations

import asyncio
import time

import pytest

from backend.auth import tickets
from lab_dash import trial_payload


@pytest.fixture
def viewer_lab(sqlite_url, tmp_path):
    from lab_helpers import Lab

    from backend.viewer.server import Viewer
    from backend.viewer.source import TrialSource
    from backend.auth.tickets import TicketChecker

    lab = Lab(sqlite_url, tmp_path)
    viewer = Viewer("127.0.0.1", 0, TrialSource(lab.app.state.session_factory),
                    TicketChecker(lab.settings, lab.app.state.session_factory))
    try:
        yield lab, viewer
    finally:
        viewer.stop()


def _listen(port: int, path: str, seconds: float = 2.5, until=None) -> bytes:
    """Everything the viewer sends one websocket client in ``seconds``, as one byte string; sooner once
    ``until(received)`` holds (a scene arrives in several messages, slower on a busy machine: a client expecting
    one waits for it, where a fixed window would cut it short)."""
    import msgspec
    import viser
    import websockets

    async def go():
        out = bytearray()
        async with websockets.connect(f"ws://127.0.0.1:{port}{path}", subprotocols=[f"viser-v{viser.__version__}"],
                                      max_size=None) as ws:
            # viser counts a client as connected (and runs the viewer's connect handler) once the browser
            # has reported its camera: send what the browser sends
            await ws.send(msgspec.msgpack.encode({
                "type": "ViewerCameraMessage", "wxyz": (1.0, 0.0, 0.0, 0.0), "position": (0.0, 0.0, 1.0),
                "fov": 1.0, "near": 0.01, "far": 100.0, "image_height": 600, "image_width": 800,
                "look_at": (0.0, 0.0, 0.0), "up_direction": (0.0, 0.0, 1.0)}))
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                try:
                    msg = await asyncio.wait_for(ws.recv(), timeout=max(0.05, end - time.monotonic()))
                except asyncio.TimeoutError:
                    break
                out += _plain(msg if isinstance(msg, bytes) else msg.encode())
                if until is not None and until(out):
                    break
        return bytes(out)

    # a thread of its own: an earlier test (Playwright's sync API) may leave an event loop running in this one
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(1) as pool:
        return pool.submit(asyncio.run, go()).result()


def _plain(frame: bytes) -> bytes:
    """A viser frame with its msgpack part decompressed (8 bytes raw size, 8 bytes zstd size, zstd msgpack,
    then the raw binary arrays), so that strings and arrays appear as they are."""
    import zstandard

    size = int.from_bytes(frame[8:16], "little")
    body = zstandard.ZstdDecompressor().decompress(frame[16:16 + size], max_output_size=1 << 30)
    return body + frame[16 + size:]


def _ticket_path(lab, trial_id, role="viewer"):
    r = lab.post(f"/trials/{trial_id}/viewer-ticket", role=role)
    assert r.status_code == 201, r.text
    return r.json()["websocket_path"]


def test_a_client_without_a_valid_ticket_gets_no_trial_data(viewer_lab):
    lab, viewer = viewer_lab
    trial_id = lab.post("/trials", trial_payload(seed=3, task="dual_switch_toggle")).json()["trial"]["id"]
    other = lab.post("/trials", trial_payload(seed=4)).json()["trial"]["id"]
    good = _ticket_path(lab, trial_id)
    ticket = good.split("ticket=")[1]
    v, token_id, _, expires, sig = ticket.split(".")
    expired, _ = tickets.issue(lab.settings, int(token_id), trial_id, now=time.time() - 3600)
    refused = {
        "no ticket": f"/trial/{trial_id}",
        "garbage": f"/trial/{trial_id}?ticket=hello",
        "forged trial": f"/trial/{other}?ticket={v}.{token_id}.{other}.{expires}.{sig}",
        "forged expiry": f"/trial/{trial_id}?ticket={v}.{token_id}.{trial_id}.{int(expires) + 9999}.{sig}",
        "another trial's ticket": f"/trial/{other}?ticket={ticket}",
        "expired": f"/trial/{trial_id}?ticket={expired}",
    }
    for why, path in refused.items():
        data = _listen(viewer.port, path)
        assert b"dual_switch_toggle" not in data and f"trial {trial_id}:".encode() not in data, why
        assert b"Not signed in" in data, why
    # the positive control: the same listener with the dashboard's ticket receives the trial
    scene = 20_000  # bytes: the path, the arrows, the panel
    label = f"trial {trial_id}:".encode()
    data = _listen(viewer.port, good, seconds=30,
                   until=lambda got: len(got) > scene and b"dual_switch_toggle" in got and label in got)
    assert b"dual_switch_toggle" in data and label in data
    assert len(data) > scene


def test_the_ticket_dies_with_its_token(viewer_lab):
    lab, viewer = viewer_lab
    trial_id = lab.post("/trials", trial_payload(seed=5)).json()["trial"]["id"]
    r = lab.post("/users", {"name": "guest", "role": "viewer"}, role="admin")
    token, token_id = r.json()["token"], r.json()["token_id"]
    r = lab.client.post(f"/api/v1/trials/{trial_id}/viewer-ticket", headers={"Authorization": f"Bearer {token}"})
    assert r.status_code == 201
    path = r.json()["websocket_path"]
    assert lab.client.delete(f"/api/v1/tokens/{token_id}", headers=lab.h("admin")).status_code == 200
    data = _listen(viewer.port, path)
    assert b"dual_button_press" not in data and b"revoked" in data
    # no ticket without a token, and none for a trial that does not exist
    assert lab.client.post(f"/api/v1/trials/{trial_id}/viewer-ticket").status_code == 401
    assert lab.post("/trials/999999/viewer-ticket", role="viewer").status_code == 404


def test_the_viewer_binds_to_localhost_by_default():
    from backend.cli import _children
    from backend.settings import Settings

    cmd = _children(Settings(), False, True)["viewer"]
    assert cmd[cmd.index("--host") + 1] == "127.0.0.1"
    cmd = _children(Settings(api_host="0.0.0.0"), False, True)["viewer"]
    assert cmd[cmd.index("--host") + 1] == "127.0.0.1"  # opening the API does not open the viewer
