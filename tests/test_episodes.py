import numpy as np
import pytest

from fardp.data.episodes import EpisodeDataset, EpisodeDatasetWriter, EpisodeError


def streams(n30=60, n10=20):
    t30 = np.arange(n30) / 30.0
    t10 = np.arange(n10) / 10.0
    pose = np.tile([0, 0, 0, 1, 0, 0, 0], (n30, 1)).astype(np.float32)
    return {
        "wrench": (t30, np.zeros((n30, 6), np.float32), 30.0),
        "tcp_pose": (t30, pose, 30.0),
        "tcp_target": (t30, pose, 30.0),
        "lowdim": (t10, np.zeros((n10, 5), np.float32), 10.0),
    }


def test_write_read_round_trip(tmp_path):
    w = EpisodeDatasetWriter(tmp_path / "d.zarr", task="dual_button_press")
    name = w.write_episode(streams(), {"seed": 3, "lane": "left"})
    w.write_episode(streams())
    ds = EpisodeDataset(tmp_path / "d.zarr")
    assert ds.task == "dual_button_press" and len(ds) == 2
    ep = ds.load(name)
    assert ep.attrs["seed"] == 3 and ep["wrench"].rate_hz == 30.0 and ep["lowdim"].data.shape == (20, 5)


def test_truncated_stream_names_episode(tmp_path):
    s = streams()
    t, d, r = s["wrench"]
    s["wrench"] = (t, d[:-5], r)
    w = EpisodeDatasetWriter(tmp_path / "d.zarr", task="x")
    with pytest.raises(EpisodeError, match="ep_000000.*wrench"):
        w.write_episode(s)


def test_incomplete_episode_on_read(tmp_path):
    w = EpisodeDatasetWriter(tmp_path / "d.zarr", task="x")
    name = w.write_episode(streams())
    w.root[name].attrs["complete"] = False
    with pytest.raises(EpisodeError, match=f"{name}: incomplete"):
        EpisodeDataset(tmp_path / "d.zarr").load(name)
