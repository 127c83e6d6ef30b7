"""The viser viewer: the scene built for a trial colours each path segment by the mode the policy
had selected at that instant, each client replays its own trial, and the embedded viewer renders."""
from __future__ import annotations

import io
import time

import numpy as np
import pytest

from backend.viewer.replay import MODE_VERTEX_COLORS, build, force_arrows, hold_mode, path_segments
from lab_dash import rollout_channels, trial_payload


def expected_mode_at(sample_t, call_t, call_mode):
    """Written out the slow way, independently of hold_mode: the newest call at or before t."""
    out = []
    for t in sample_t:
        before = [m for ct, m in zip(call_t, call_mode) if ct <= t]
        out.append(int((before[-1] if before else call_mode[0]) >= 0.5))
    return np.array(out)


def test_segment_colours_follow_the_mode_trace():
    ch = rollout_channels(seed=1)
    replay = build(1, "t", ch, {})
    points, colors = path_segments(replay.path, replay.mode)
    t = ch["tcp_x"][0]
    mode = expected_mode_at(t, *ch["mode"])
    assert 0 < mode.sum() < len(mode)  # the trial switches from l to h
    want = np.array([MODE_VERTEX_COLORS[m] for m in mode])
    np.testing.assert_array_equal(colors[:, 0], want[:-1])
    np.testing.assert_array_equal(colors[:, 1], want[1:])
    np.testing.assert_allclose(points[:, 0, 0], ch["tcp_x"][1][:-1], rtol=1e-6)
    arrows = force_arrows(replay.path, replay.force)
    lengths = np.linalg.norm(arrows[:, 1] - arrows[:, 0], axis=1)
    assert len(arrows) and (lengths >= 0.005 - 1e-6).all()  # no noise dots before contact


def test_hold_mode_before_the_first_call_and_without_calls():
    assert hold_mode(np.array([0.0, 0.5, 1.0]), np.array([0.4, 0.9]), np.array([1.0, 0.0])).tolist() == [1, 1, 0]
    assert hold_mode(np.array([0.0]), np.zeros(0), np.zeros(0)).tolist() == [-1]


def _wait_for_sessions(viewer, n, timeout=20.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        loaded = [s for s in viewer.sessions.values() if s.replay is not None]
        if len(loaded) >= n:
            return loaded
        time.sleep(0.1)
    raise AssertionError(f"{n} viewer clients did not load a trial: {viewer.sessions}")


def _viewer_url(dash, trial_id):
    """What the trial page builds: the viewer's page, its websocket path with a ticket from the API."""
    from urllib.parse import quote

    port = dash.viewer.port
    ws_path = dash.lab.post(f"/trials/{trial_id}/viewer-ticket", role="viewer").json()["websocket_path"]
    return f"http://127.0.0.1:{port}/?websocket={quote(f'ws://127.0.0.1:{port}{ws_path}', safe='')}"


@pytest.mark.browser
def test_each_client_replays_its_own_trial_with_mode_colours(dash, chromium):
    a = dash.upload(trial_payload(seed=1))
    b = dash.upload(trial_payload(seed=2, method="fardp", outcome="failure", lane="right"))
    # two users: a browser context (window) each, so neither is a background tab that gets no animation frames
    # (Playwright's click waits for two of them); a small viewport, as both render the 3D scene in software
    contexts = [chromium.new_context(viewport={"width": 800, "height": 600}) for _ in range(2)]
    pages = [c.new_page() for c in contexts]
    try:
        for p, trial_id in zip(pages, (a, b)):
            p.goto(_viewer_url(dash, trial_id))
        sessions = _wait_for_sessions(dash.viewer, 2)
        assert sorted(s.replay.trial_id for s in sessions) == sorted([a, b])
        for s in sessions:
            ch = rollout_channels(seed=1 if s.replay.trial_id == a else 2)
            mode = expected_mode_at(ch["tcp_x"][0], *ch["mode"])
            np.testing.assert_array_equal(s.segment_colors[:, 0], [MODE_VERTEX_COLORS[m] for m in mode[:-1]])
        # play in the first client: its time advances, its σ/force cursor and TCP marker follow, the other waits
        first = next(s for s in sessions if s.replay.trial_id == a)
        other = next(s for s in sessions if s is not first)
        # the click as a DOM event: a real mouse click waits for the renderer's input pipeline, which two tabs
        # rendering WebGL in software on a loaded 2-core machine can starve for longer than any timeout
        pages[0].get_by_role("button", name="Play / pause").dispatch_event("click")
        deadline = time.monotonic() + 15
        while float(first.time.value) < 1.5 and time.monotonic() < deadline:
            time.sleep(0.1)
        pages[0].get_by_role("button", name="Play / pause").dispatch_event("click")  # pause, then compare at rest
        # wait until the paused state settles: the browser may still echo a slider value from before the pause
        deadline = time.monotonic() + 10
        t_now = float(first.time.value)
        while time.monotonic() < deadline:
            time.sleep(0.5)
            t_next = float(first.time.value)
            if t_next == t_now and first.figure.layout.shapes[0].x0 == pytest.approx(t_now):
                break
            t_now = t_next
        # it advanced (under load the browser may echo back a slightly older slider value after the pause,
        # so only 'moved forward' is asserted, not how far); the other client stayed at its start
        assert t_now > float(first.time.min) + 0.1 and float(other.time.value) == other.time.min
        i = first.replay.index_at(t_now)
        assert first.figure.layout.shapes[0].x0 == pytest.approx(t_now)
        np.testing.assert_allclose(first.handles["tcp"].position, first.replay.path[i], atol=1e-6)
    finally:
        for c in contexts:
            c.close()


@pytest.mark.browser
def test_embedded_viewer_renders(dash, page, tmp_path):
    from PIL import Image

    trial_id = dash.upload(trial_payload(seed=4))
    dash.sign_in(page, "viewer")
    page.goto(f"{dash.url}/trials/{trial_id}")
    page.wait_for_selector("#trial-root[data-ready=true]", timeout=20_000)
    from urllib.parse import unquote

    page.wait_for_function("document.getElementById('viewer-frame').src.includes('ticket')", timeout=20_000)
    assert f"/trial/{trial_id}?ticket=v1." in unquote(page.get_attribute("#viewer-frame", "src"))
    session = _wait_for_sessions(dash.viewer, 1)[0]
    assert session.replay.trial_id == trial_id
    frame = page.frame_locator("#viewer-frame")
    frame.locator("canvas").first.wait_for(timeout=20_000)
    time.sleep(2)  # the first frames of the scene
    png = page.locator("#viewer-frame").screenshot(path=str(tmp_path / "viewer.png"))
    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).reshape(-1, 3)
    colours = len(np.unique(img // 8, axis=0))
    assert img.std() > 10 and colours > 50, f"the viewer looks blank ({colours} colours, std {img.std():.1f})"
