"""The runtime's recording path (SensorHub -> MultiRateRecorder -> episode dataset) keeps jittered,
out-of-phase device streams on one clock, so readers align them to the right samples; and the safety
checks that need no robot."""
from __future__ import annotations

import numpy as np
import pytest

from fardp.data.episodes import EpisodeDataset, EpisodeDatasetWriter
from fardp.recorder import MultiRateRecorder
from fardp.data.windows import _index_at
from fardp.robot.base import Frame, RobotState
from fardp.robot.safety import SafetyConfig, SafetyMonitor
from fardp.robot.sensing import SensorHub

T0 = 1000.0  # host clock at episode start


def _fake_streams(seed=0, seconds=3.0):
    """Ticks at 100 Hz with jitter; the arm's state is measured 0-4 ms before each tick (so its stamps are
    out of phase with the ticks); a 30 fps camera starts 13 ms in, with its own jitter. Each sample
    carries its true measurement time in its value, so alignment can be checked exactly."""
    rng = np.random.default_rng(seed)
    ticks = np.arange(0, seconds, 0.01) + rng.uniform(0, 0.003, int(seconds * 100))
    state_t = ticks - rng.uniform(0, 0.004, len(ticks))
    cam_t = 0.013 + np.arange(0, seconds, 1 / 30) + rng.uniform(-0.004, 0.004, int(np.ceil(seconds * 30)))
    return ticks, state_t, cam_t


def test_jittered_out_of_phase_streams_align(tmp_path):
    ticks, state_t, cam_t = _fake_streams()
    rec = MultiRateRecorder()
    hub = SensorHub(T0, rec)
    ci = 0
    for tk, ts in zip(ticks, state_t):
        frames = {}
        while ci < len(cam_t) and cam_t[ci] <= tk:  # the newest frame the camera thread holds at this tick
            ci += 1
        if ci:
            f = cam_t[ci - 1]
            img = np.full((8, 8, 3), ci - 1, dtype=np.uint8)  # frame number in the pixels
            frames["rgb_wrist"] = Frame(T0 + f, img)
        pose = np.array([ts, 0, 0, 1, 0, 0, 0])
        st = RobotState(t=T0 + ts, tcp_pose=pose, wrench=np.array([ts, 0, 0, 0, 0, 0]))
        hub.on_tick(float(tk), st, pose, pose, frames)
    w = EpisodeDatasetWriter(tmp_path / "d.zarr", task="dual_button_press")
    rec.write(w, attrs={"source": "real"})
    ep = EpisodeDataset(tmp_path / "d.zarr").load("ep_000000")
    wr, cam = ep["wrench"], ep["rgb_wrist"]

    # the stored stamps are the measurement times, and the values belong to them
    np.testing.assert_allclose(wr.data[:, 0], wr.t, atol=1e-6)
    assert set(np.round(wr.t, 9)) <= set(np.round(state_t, 9))
    # 30 Hz grid: one sample per 1/30 s tick, spacing near 33 ms despite the jitter
    assert abs(len(wr.t) - 90) <= 2
    assert np.median(np.diff(wr.t)) == pytest.approx(1 / 30, rel=0.1)
    # camera thinned from ~30 fps to ~10 Hz, each kept frame stamped with its own capture time
    assert abs(len(cam.t) - 30) <= 3 and np.all(np.diff(cam.t) > 0.07)
    frame_no = cam.data[:, 0, 0, 0].astype(int)
    np.testing.assert_allclose(cam.t, cam_t[frame_no], atol=1e-9)
    # a reader aligns each camera frame with the newest wrench sample measured at or before it
    idx = _index_at(wr.t, cam.t)
    for k, tf in enumerate(cam.t):
        if tf < wr.t[0]:
            continue
        assert wr.t[idx[k]] <= tf + 1e-9
        assert idx[k] == len(wr.t) - 1 or wr.t[idx[k] + 1] > tf
    # the observation a policy gets has the same, causal alignment
    obs = hub.obs(float(ticks[-1]))
    assert obs["wrench_t"][-1] <= ticks[-1] and obs["image_t"][-1] <= ticks[-1]
    np.testing.assert_allclose(obs["wrench"][:, 0], obs["wrench_t"], atol=1e-9)


def _state(t, p, f=0.0):
    return RobotState(t=t, tcp_pose=np.array([*p, 1, 0, 0, 0], dtype=float), wrench=np.array([f, 0, 0, 0, 0, 0]))


def test_safety_checks():
    m = SafetyMonitor(SafetyConfig(workspace_lo=(0, -0.5, 0), workspace_hi=(1, 0.5, 1), max_speed=0.2,
                                   max_force=30, stale_s=0.1))
    assert m.check_state(10.0, _state(10.0, (0.5, 0, 0.5))) is None
    assert "old" in m.check_state(10.5, _state(10.3, (0.5, 0, 0.5)))
    assert m.check_state(10.0, _state(10.0, (1.2, 0, 0.5))).startswith("workspace")
    assert m.check_state(10.0, _state(10.0, (0.5, 0, 0.5), f=31)).startswith("wrench")
    assert m.check_command(np.array([0.5, 0, -0.1, 1, 0, 0, 0])).startswith("workspace")
    m.reset()
    reasons = [m.check_state(20 + i * 0.01, _state(20 + i * 0.01, (0.5 + i * 0.005, 0, 0.5))) for i in range(10)]
    assert any(r and r.startswith("speed") for r in reasons)  # 0.5 m/s > 0.2 m/s
    m.reset()
    slow = [m.check_state(30 + i * 0.01, _state(30 + i * 0.01, (0.5 + i * 0.001, 0, 0.5))) for i in range(10)]
    assert not any(slow)  # 0.1 m/s is fine
    assert m.check_cameras(5.0, {"rgb_wrist": 4.0}).startswith("watchdog")
