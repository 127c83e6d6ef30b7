"""Recorder round trip, `fardp demos` datasets, the demos pipeline stage, and `fardp render`."""
import struct
import zlib

import numpy as np
import pytest

from fardp.cli import main
from fardp.data.episodes import EpisodeDataset, EpisodeDatasetWriter
from fardp.recorder import MultiRateRecorder
from fardp.records import LANES


def test_recorder_round_trip_through_the_episode_dataset(tmp_path):
    rec = MultiRateRecorder()
    rng = np.random.default_rng(0)
    wrench = rng.normal(size=(31, 6))
    for i in range(31):
        rec.add("wrench", i / 30, wrench[i])
        rec.add("tcp_pose", i / 30, [i, 0, 0, 1, 0, 0, 0])
        rec.add("tcp_target", i / 30, [i + 0.5, 0, 0, 1, 0, 0, 0])
    frames = rng.integers(0, 255, size=(11, 8, 8, 3), dtype=np.uint8)
    for i in range(11):
        rec.add("rgb_wrist", i / 10, frames[i])
    rec.add("rgb_wrist", 1.0, frames[0])  # a repeated callback is dropped, not an error
    assert rec.dropped["rgb_wrist"] == 1
    with pytest.raises(KeyError, match="unknown stream"):
        rec.add("joint_torque", 0.0, [0.0])
    writer = EpisodeDatasetWriter(tmp_path / "d.zarr", task="dual_button_press")
    name = rec.write(writer, attrs={"seed": 7, "lane": "left", "success": True, "source": "real"})
    ep = EpisodeDataset(tmp_path / "d.zarr").load(name)
    np.testing.assert_allclose(ep["wrench"].data, wrench.astype(np.float32))
    np.testing.assert_allclose(ep["wrench"].t, np.arange(31) / 30)
    assert ep["wrench"].rate_hz == 30 and ep["rgb_wrist"].rate_hz == 10
    np.testing.assert_array_equal(ep["rgb_wrist"].data, frames)
    assert ep["rgb_wrist"].data.dtype == np.uint8
    assert ep.attrs["lane"] == "left" and ep.attrs["seed"] == 7


def test_fardp_demos_writes_a_readable_dataset(tmp_path, capsys):
    out = tmp_path / "button.zarr"
    rc = main(["demos", "--task", "button", "--episodes", "3", "--out", str(out), "--workers", "1",
               "--no-cameras", "--no-progress", "--seed", "4"])
    assert rc == 0
    ds = EpisodeDataset(out)
    assert len(ds) == 3 and ds.task == "dual_button_press"
    seeds = set()
    for ep in ds:
        assert ep.attrs["success"] is True and ep.attrs["source"] == "sim"
        assert ep.attrs["lane"] in LANES and ep.attrs["lane"] == ep.attrs["scripted_lane"]
        assert set(ep.attrs["params"]) == {"button_stiffness", "button_threshold"}
        seeds.add(ep.attrs["seed"])
        for s in ("wrench", "tcp_pose", "tcp_target", "lowdim"):
            assert s in ep.streams
        assert 25 < np.diff(ep["wrench"].t).size / ep.duration < 35  # ~30 Hz
        assert 9 < ep["lowdim"].t.size / ep.duration < 11  # ~10 Hz
        # the recorded target ends where the demonstrator retracted to (its retract is recorded)
        assert ep["tcp_target"].data[-1, 0] < ep["tcp_target"].data[:, 0].max() - 0.02
    assert len(seeds) == 3
    assert "wrote 3 episodes" in capsys.readouterr().out


def test_fardp_demos_rejects_an_unknown_task(tmp_path):
    with pytest.raises(SystemExit, match="known tasks"):
        main(["demos", "--task", "cup", "--episodes", "1", "--out", str(tmp_path / "x.zarr")])


def test_demos_with_two_workers_and_cameras_and_the_pipeline_stage(tmp_path):
    from fardp.pipeline import JobSpec, run_stage

    spec = JobSpec(task="dual_switch_toggle", preset="tiny", overrides=["demos.episodes=2", "demos.workers=2",
                                                                         "sim.cameras=true", "sim.image_size=24"])
    result = run_stage("demos", spec, tmp_path)
    assert result["episodes"] == 2
    ds = EpisodeDataset(tmp_path / "demos" / "demos.zarr")
    ep = ds.load(ds.names[0])
    assert ep["rgb_wrist"].data.shape[1:] == (24, 24, 3) and ep["rgb_third"].data.shape[1:] == (24, 24, 3)
    assert (tmp_path / "demos" / "DONE.json").exists()


def _png_size(path):
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    w, h = struct.unpack(">II", data[16:24])
    idat = data[data.index(b"IDAT") + 4:data.index(b"IEND") - 8]
    raw = zlib.decompress(idat)
    assert len(raw) == h * (1 + 3 * w)
    return w, h


def test_fardp_render_writes_a_contact_sheet(tmp_path):
    out = tmp_path / "sheet.png"
    assert main(["render", "--task", "box", "--seed", "1", "--out", str(out), "--frames", "3", "--size", "32"]) == 0
    w, h = _png_size(out)
    assert (w, h) == (3 * 32 + 4 * 4, 2 * 32 + 3 * 4)  # 3 instants x 2 cameras with 4 px gaps
