"""The window sampler lines streams up by timestamp and reports bad episodes by name."""
import numpy as np
import pytest

from fardp.data.episodes import EpisodeDataset, EpisodeDatasetWriter, EpisodeError
from fardp.data.windows import (ACTION_H, ACTION_L, LOWDIM, PROPRIO, REF_POSE, WRENCH_H, WRENCH_L, DataConfig,
                                WindowDataset, split_episodes)
from fardp.policies.common.config import TimingConfig


def ramp_episode(seconds=4.0, jitter=0.0, phase=0.0, seed=0):
    """Streams whose values encode their own timestamp: x position = t, wrench fx = t, lowdim = t."""
    rng = np.random.default_rng(seed)
    t30 = np.arange(int(seconds * 30)) / 30 + phase + rng.uniform(0, jitter, int(seconds * 30))
    t10 = np.arange(int(seconds * 10)) / 10 + rng.uniform(0, jitter, int(seconds * 10))
    pose = np.zeros((len(t30), 7), np.float32)
    pose[:, 0], pose[:, 3] = t30, 1.0
    wrench = np.zeros((len(t30), 6), np.float32)
    wrench[:, 0] = t30
    return {"wrench": (t30, wrench, 30.0), "tcp_pose": (t30, pose, 30.0), "tcp_target": (t30, pose, 30.0),
            "lowdim": (t10, t10[:, None].astype(np.float32).repeat(3, 1), 10.0)}


def test_windows_align_streams_by_time(tmp_path):
    w = EpisodeDatasetWriter(tmp_path / "d.zarr", task="x")
    w.write_episode(ramp_episode(jitter=0.004, phase=0.002))
    ds = EpisodeDataset(tmp_path / "d.zarr")
    tm = TimingConfig()
    win = WindowDataset(ds, ds.names, tm, DataConfig(), obs="lowdim")
    a = win.arrays
    i = 10  # anchor at the camera frame ~t0 = 1.1 s
    t0 = a[LOWDIM][i, -1, 0]
    assert abs(a[REF_POSE][i, 0] - t0) < 1 / 30 + 0.005  # reference pose sampled at t0
    np.testing.assert_allclose(a[LOWDIM][i, :, 0], [t0 - 0.1, t0], atol=0.006)
    t_s = t0 - 0.1
    # action j of mode h is the target at t_s + j/30, relative to the pose at t0
    rel_h = a[ACTION_H][i, :, 0] + a[REF_POSE][i, 0]
    np.testing.assert_allclose(rel_h, t_s + np.arange(48) / 30, atol=1 / 30 + 0.006)
    np.testing.assert_allclose(a[ACTION_L][i, :, 0], a[ACTION_H][i, ::3, 0], atol=1e-6)
    # force token j carries the sample latency_steps earlier; warm-up samples come first
    warm = tm.force_warmup
    expect = t_s + (np.arange(-warm, 48) - tm.latency_steps_h) / 30
    np.testing.assert_allclose(a[WRENCH_H][i, :, 0], expect, atol=1 / 30 + 0.006)
    assert np.all(a[WRENCH_H][i, :, 0] <= t_s + (np.arange(-warm, 48) - tm.latency_steps_h) / 30 + 0.006)  # never from the future
    # the 10 Hz wrench of mode l is the 30 Hz stream read one low-frequency step (latency) before each position
    np.testing.assert_allclose(a[WRENCH_L][i, 2:, 0], t_s + (np.arange(16) - tm.latency_steps_l) / 10, atol=1 / 30 + 0.006)
    assert a[PROPRIO].shape[1:] == (2, 9)


def test_end_at_success_drops_only_the_windows_after_the_task_was_done(tmp_path):
    w = EpisodeDatasetWriter(tmp_path / "d.zarr", task="x")
    w.write_episode(ramp_episode(), {"success_t": 2.0})  # a demo that runs on for 2 s after its success
    w.write_episode(ramp_episode(seed=1))  # no success_t (e.g. a real-robot episode): all windows stay
    ds = EpisodeDataset(tmp_path / "d.zarr")
    tm = TimingConfig()
    full = [WindowDataset(ds, [n], tm, DataConfig(), obs="lowdim") for n in ds.names]
    cut = [WindowDataset(ds, [n], tm, DataConfig(end_at_success=True), obs="lowdim") for n in ds.names]
    t0_full, t0_cut = (w_.arrays[LOWDIM][:, -1, 0] for w_ in (full[0], cut[0]))
    assert t0_cut.max() <= 2.0 + 1e-6 and t0_full.max() > 3.5
    np.testing.assert_array_equal(t0_cut, t0_full[t0_full <= 2.0 + 1e-6])  # the same windows up to success_t
    # the futures of the kept windows still read the recorded targets past success_t
    np.testing.assert_array_equal(cut[0].arrays[ACTION_H], full[0].arrays[ACTION_H][: len(t0_cut)])
    assert len(cut[1]) == len(full[1])


def _press_and_retract_episode():
    """A demo that pushes along +x until 2.0 s, holds 0.5 mm short of its furthest target until 2.5 s, then
    retracts 30 mm over 1 s; success is decided at 2.8 s, during the retract."""
    s = ramp_episode()
    t30, pose, _ = s["tcp_target"]
    target = pose.copy()
    x = np.where(t30 < 2.0, 0.01 * t30, 0.0195)
    target[:, 0] = np.where(t30 < 2.5, x, 0.0195 - 0.03 * np.clip(t30 - 2.5, 0, 1))
    s["tcp_target"] = (t30, target, 30.0)
    return s


def test_end_at_retract_ends_the_windows_where_the_retract_starts_and_no_chunk_holds_it(tmp_path):
    w = EpisodeDatasetWriter(tmp_path / "d.zarr", task="x")
    w.write_episode(_press_and_retract_episode(), {"success_t": 2.8})
    ds = EpisodeDataset(tmp_path / "d.zarr")
    tm = TimingConfig()
    before = WindowDataset(ds, ds.names, tm, DataConfig(end_at_success=True), obs="lowdim")
    after = WindowDataset(ds, ds.names, tm, DataConfig(end_at_success=True, end_at_retract=True), obs="lowdim")
    t0_before, t0_after = before.arrays[LOWDIM][:, -1, 0], after.arrays[LOWDIM][:, -1, 0]
    assert t0_before.max() > 2.7 and 2.3 < t0_after.max() <= 2.5  # the hold is kept, the retract is not
    # with success_t alone, windows plan the retract; with the rule, no target goes back more than the hold's
    back = lambda a: (a[ACTION_H][:, :, 0] + a[REF_POSE][:, :1]).max(1) - (a[ACTION_H][:, -1, 0] + a[REF_POSE][:, 0])  # noqa: E731
    assert back(before.arrays).max() > 0.02
    assert back(after.arrays).max() <= 0.0005 + 1e-6
    # up to the retract the windows and the futures that end before it are the same
    n = len(after)
    np.testing.assert_array_equal(t0_after, t0_before[:n])
    early = (t0_after - 0.1 + 47 / 30) < 2.49
    assert early.sum() >= 5
    np.testing.assert_array_equal(after.arrays[ACTION_H][early], before.arrays[ACTION_H][:n][early])


def test_end_at_retract_keeps_success_t_when_nothing_is_retracting_there(tmp_path):
    w = EpisodeDatasetWriter(tmp_path / "d.zarr", task="x")
    w.write_episode(ramp_episode(), {"success_t": 2.0})  # the target still moves forward at success_t
    ds = EpisodeDataset(tmp_path / "d.zarr")
    tm = TimingConfig()
    a = WindowDataset(ds, ds.names, tm, DataConfig(end_at_success=True), obs="lowdim")
    b = WindowDataset(ds, ds.names, tm, DataConfig(end_at_success=True, end_at_retract=True), obs="lowdim")
    np.testing.assert_array_equal(a.arrays[LOWDIM], b.arrays[LOWDIM])
    assert b.arrays[ACTION_H][-1, -1, 0] == pytest.approx(2.0 - b.arrays[REF_POSE][-1, 0], abs=1 / 30)  # held from 2 s


def test_missing_stream_is_reported_by_episode(tmp_path):
    w = EpisodeDatasetWriter(tmp_path / "d.zarr", task="x")
    s = ramp_episode()
    del s["lowdim"]
    w.write_episode(s, name="ep_000007")
    ds = EpisodeDataset(tmp_path / "d.zarr")
    with pytest.raises(EpisodeError, match="ep_000007.*lowdim"):
        WindowDataset(ds, ds.names, TimingConfig(), DataConfig(), obs="lowdim")
    with pytest.raises(EpisodeError, match="ep_000007.*rgb_wrist"):
        WindowDataset(ds, ds.names, TimingConfig(), DataConfig(), obs="images")


def test_split_holds_out_calibration_episodes():
    names = [f"ep_{i:06d}" for i in range(10)]
    s = split_episodes(names, DataConfig(calib_fraction=0.2))
    assert s["calib"] == names[8:] and s["train"] == names[:8] and not set(s["train"]) & set(s["calib"])
    with pytest.raises(EpisodeError, match="too few"):
        split_episodes(names[:1], DataConfig(calib_fraction=0.5))


def test_obs_noise_touches_only_the_scene_input_and_is_reproducible():
    import numpy as np

    from fardp.data.windows import ACTION_H, LOWDIM, PROPRIO, WRENCH_H, add_obs_noise

    rng = np.random.default_rng(0)
    batch = {PROPRIO: np.zeros((64, 2, 9), np.float32), LOWDIM: np.zeros((64, 2, 10), np.float32),
             ACTION_H: np.ones((64, 48, 9), np.float32), WRENCH_H: np.ones((64, 60, 6), np.float32)}
    noisy = add_obs_noise(batch, 0.3, np.random.default_rng(1))
    assert noisy[LOWDIM].std() == pytest.approx(0.3, rel=0.05) and noisy[LOWDIM].dtype == np.float32
    assert np.all(batch[LOWDIM] == 0)  # the input batch is untouched
    assert all(noisy[k] is batch[k] for k in (PROPRIO, ACTION_H, WRENCH_H))
    assert np.array_equal(add_obs_noise(batch, 0.3, np.random.default_rng(1))[LOWDIM], noisy[LOWDIM])
    assert add_obs_noise(batch, 0.0, rng) is batch


def test_start_windows_get_their_share_of_each_batch(tmp_path):
    w = EpisodeDatasetWriter(tmp_path / "d.zarr", task="x")
    for seed in range(3):
        w.write_episode(ramp_episode(seconds=6.0, seed=seed))
    ds = EpisodeDataset(tmp_path / "d.zarr")
    win = WindowDataset(ds, ds.names, TimingConfig(), DataConfig(start_batch_fraction=0.25, start_window_s=0.3))
    # the start windows are each episode's first three anchors (t0 = 0.1, 0.2, 0.3 s), and only those
    assert np.array_equal(win.start_windows, (win.episode_start[:, None] + np.arange(3)).ravel())
    np.testing.assert_allclose(win.arrays[LOWDIM][win.start_windows, -1, 0], np.tile([0.1, 0.2, 0.3], 3), atol=1e-6)
    draws = np.concatenate([win.sample_indices(np.random.default_rng(s), 64) for s in range(50)])
    share = np.isin(draws, win.start_windows).mean()
    uniform = len(win.start_windows) / len(win)  # ~5%
    assert share == pytest.approx(0.25 + 0.75 * uniform, abs=0.02)
    # at fraction 0 the draw is exactly the plain uniform one, so existing runs keep their batches
    plain = WindowDataset(ds, ds.names, TimingConfig(), DataConfig())
    assert np.array_equal(plain.sample_indices(np.random.default_rng(3), 64),
                          np.random.default_rng(3).integers(0, len(plain), 64))
    with pytest.raises(ValueError, match="start_batch_fraction"):
        DataConfig(start_batch_fraction=1.0)


def test_wrench_noise_is_fresh_per_batch_in_newtons_and_leaves_the_rest_alone(tmp_path):
    w = EpisodeDatasetWriter(tmp_path / "d.zarr", task="x")
    w.write_episode(ramp_episode(seconds=6.0))
    ds = EpisodeDataset(tmp_path / "d.zarr")
    clean = WindowDataset(ds, ds.names, TimingConfig(), DataConfig())
    noisy = WindowDataset(ds, ds.names, TimingConfig(), DataConfig(wrench_noise_std=0.2))
    nz = clean.fit_normalizer()
    a = clean.training_batch(np.random.default_rng(0), 256, nz)
    b = noisy.training_batch(np.random.default_rng(0), 256, nz)
    c = noisy.training_batch(np.random.default_rng(1), 256, nz)
    for key in (ACTION_H, ACTION_L, PROPRIO, LOWDIM):
        assert np.array_equal(a[key], b[key])  # same windows, only the wrench changes
    scale = nz.stats["wrench"]["scale"]
    for key in (WRENCH_H, WRENCH_L):
        diff_n = (b[key] - a[key]) * scale  # back in N and N m
        np.testing.assert_allclose(diff_n.reshape(-1, 6).std(0), [0.2, 0.2, 0.2, 0.02, 0.02, 0.02], rtol=0.05)
    assert not np.allclose(b[WRENCH_H] - a[WRENCH_H], c[WRENCH_H] - clean.batch(
        clean.sample_indices(np.random.default_rng(1), 256), nz)[WRENCH_H])  # a new draw each batch
    with pytest.raises(ValueError, match="wrench_noise_std"):
        DataConfig(wrench_noise_std=-0.1)


def test_a_wrench_deadband_erases_free_motion_noise_in_training_and_at_run_time_alike(tmp_path):
    """Two demos that differ only in their sensor noise give identical wrench inputs below the band, so a
    network cannot tell them apart by it; a contact force passes, shifted by the band."""
    import torch

    from fardp.data.windows import Normalizer

    rng = np.random.default_rng(0)
    w = EpisodeDatasetWriter(tmp_path / "d.zarr", task="x")
    for seed in (0, 1):
        ep = ramp_episode(seconds=4.0)
        t, wrench, hz = ep["wrench"]
        noisy = rng.normal(0, 0.2, wrench.shape).astype(np.float32) * np.array([1, 1, 1, .1, .1, .1], np.float32)
        noisy[len(t) // 2:, 0] += 5.0  # in contact for the second half
        ep["wrench"] = (t, noisy, hz)
        w.write_episode(ep)
    ds = EpisodeDataset(tmp_path / "d.zarr")
    banded = WindowDataset(ds, ds.names, TimingConfig(), DataConfig(wrench_deadband=0.8))
    nz = banded.fit_normalizer()
    first = [banded.batch(np.array([s]), nz)[WRENCH_H][0] for s in banded.episode_start]
    np.testing.assert_array_equal(first[0], first[1])  # the free-motion start windows no longer differ
    plain = Normalizer.fit(banded.arrays)  # without the band the two starts differ by their noise
    assert not np.array_equal(*(plain.normalize("wrench", banded.arrays[WRENCH_H][s]) for s in banded.episode_start))
    # the run-time path (a checkpoint's normaliser, torch or numpy input) applies the same band
    again = Normalizer.from_state_dict(nz.state_dict())
    contact = np.array([[5.3, 0.1, -0.3, 0.05, 0.0, 0.0]], np.float32)
    expect = (np.array([[4.5, 0, 0, 0, 0, 0]], np.float32) - nz.stats["wrench"]["shift"]) / nz.stats["wrench"]["scale"]
    np.testing.assert_allclose(again.normalize("wrench", contact), expect, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(again.normalize("wrench", torch.from_numpy(contact)).numpy(), expect, rtol=1e-5, atol=1e-6)
    # a component that never left the band in the demos (fy here) still maps a reading past it to a sane value
    assert again.normalize("wrench", np.array([[0, 1.6, 0, 0, 0, 0]], np.float32))[0, 1] == pytest.approx(1.0, abs=1e-3)
    with pytest.raises(ValueError, match="wrench_deadband"):
        DataConfig(wrench_deadband=-1.0)
