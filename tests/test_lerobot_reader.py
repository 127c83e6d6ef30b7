"""LeRobot's own reader (``LeRobotDataset`` of the standalone ``lerobot-dataset`` package) loads a
dataset that ``fardp export lerobot`` wrote and gives a frame of every feature, at the right time.

Two parts of that package cannot run beside the CPU build of torch 2.13, and are replaced here (see
docs/lerobot.md): ``torchvision``, whose PyPI wheel links CUDA libraries, is imported at module level
for image transforms that this test does not use, so it is stubbed when it cannot load; and the video
decoder (torchcodec, also a CUDA wheel; torchvision >= 0.25 has no VideoReader left for the "pyav"
backend) is replaced by PyAV with LeRobot's rule: the frame nearest each query time, within
``tolerance_s``, else an error. Everything else -- info.json, the episodes and tasks tables, the
parquet frames through ``datasets``, the timestamp checks, the episode's video file and offset -- is
LeRobot's code. The test skips, saying so, when the package is not installed; `.ci/run` installs it
into an environment of its own (it pins numpy < 2.3) and runs this test there.
"""
from __future__ import annotations

import importlib
import os
import sys
import types

import numpy as np
import pytest


def _import_reader():
    """LeRobot's ``lerobot_dataset`` module; torchvision stubbed where it is missing or cannot load."""
    try:
        return importlib.import_module("ledataset.datasets.lerobot_dataset")
    except ModuleNotFoundError as e:
        if e.name and e.name.split(".")[0] == "ledataset":
            if os.environ.get("FARDP_REQUIRE_LEROBOT_READER"):  # `./lab test-lerobot-reader` installed it: must be there
                raise
            pytest.skip("lerobot-dataset is not installed here (it pins numpy < 2.3, so it lives in an environment "
                        "of its own: run `./lab test-lerobot-reader`, as .ci/run does; see docs/lerobot.md)")
        if e.name != "torchvision":  # lerobot-dataset imports torchvision without declaring it
            raise
    except (RuntimeError, OSError):  # a PyPI torchvision: its CUDA-linked ops fail to register beside CPU torch
        pass
    for name in [m for m in sys.modules if m == "torchvision" or m.startswith(("torchvision.", "ledataset"))]:
        del sys.modules[name]
    stub = types.ModuleType("torchvision")
    stub.transforms = types.SimpleNamespace(ToTensor=None)  # imported at module level, used for PIL images only
    sys.modules["torchvision"] = stub
    return importlib.import_module("ledataset.datasets.lerobot_dataset")


def _decode_with_pyav(video_path, timestamps, tolerance_s, backend=None):
    """LeRobot's decode contract, through PyAV: (len(timestamps), 3, H, W) float in [0, 1]."""
    import av
    import torch

    with av.open(str(video_path)) as container:
        stream = container.streams.video[0]
        frames = [(float(f.pts * stream.time_base), f.to_ndarray(format="rgb24")) for f in container.decode(stream)]
    times = np.array([t for t, _ in frames])
    out = []
    for ts in timestamps:
        i = int(np.argmin(np.abs(times - ts)))
        assert abs(times[i] - ts) < tolerance_s, f"no frame within {tolerance_s} s of {ts} in {video_path}"
        out.append(torch.from_numpy(frames[i][1]).permute(2, 0, 1).float() / 255)
    return torch.stack(out)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    from fardp.cli import main as cli_main

    d = tmp_path_factory.mktemp("lerobot-reader")
    assert cli_main(["demos", "--task", "dual_button_press", "--episodes", "2", "--out", str(d / "demos.zarr"),
                     "--cameras", "--image-size", "32", "--workers", "1", "--no-progress"]) == 0
    assert cli_main(["export", "lerobot", "--data", str(d / "demos.zarr"), "--out", str(d / "lerobot")]) == 0
    return d


def test_lerobots_reader_loads_the_export_and_iterates_every_feature(exported, monkeypatch):
    import socket

    def refuse(*args, **kwargs):  # a local folder: LeRobot must not reach for the hub
        raise AssertionError(f"a network connection was attempted: {args}")

    module = _import_reader()
    monkeypatch.setattr(socket.socket, "connect", refuse)
    monkeypatch.setattr(socket, "create_connection", refuse)
    monkeypatch.setattr(module, "decode_video_frames", _decode_with_pyav)
    ds = module.LeRobotDataset("local/fardp-export", root=exported / "lerobot", video_backend="pyav")
    assert ds.meta.info["codebase_version"] == "v3.0" and ds.fps == 30
    assert ds.num_episodes == 2 and len(ds) == ds.meta.total_frames
    assert set(ds.meta.video_keys) == {"observation.images.wrist", "observation.images.third"}

    from fardp.data.episodes import EpisodeDataset
    from fardp.data.lerobot.frame_clock import hold_indices, interpolate

    source = EpisodeDataset(exported / "demos.zarr")
    second = ds.meta.episodes[1]
    for idx in (0, second["dataset_from_index"] + 40, len(ds) - 1):
        item = ds[idx]
        for key in ds.meta.features:
            assert key in item, f"the reader gave no {key}"
        ep = source.load(source.names[int(item["episode_index"])])
        t = float(item["timestamp"])  # frame 0 of both episodes sits at t = 0 of the episode clock
        assert item["task"] == "dual_button_press"
        want_pose = interpolate(ep["tcp_pose"].t, ep["tcp_pose"].data, np.array([t]), quaternion_at=3)[0]
        np.testing.assert_allclose(item["observation.state"].numpy(), want_pose, atol=1e-5)
        want_lowdim = ep["lowdim"].data[hold_indices(ep["lowdim"].t, np.array([t]))[0]]
        np.testing.assert_array_equal(item["observation.lowdim"].numpy(), want_lowdim)
        image = (item["observation.images.wrist"].permute(1, 2, 0).numpy() * 255)
        want_image = ep["rgb_wrist"].data[hold_indices(ep["rgb_wrist"].t, np.array([t]))[0]]
        assert np.abs(image - want_image).mean() < 10  # AV1 at 32 px: a few levels
    assert ds.meta.stats["observation.wrench"]["mean"].shape == (6,)

    # LeRobot's history query (what its policies train with): frames before "now" at the frame rate.
    history = module.LeRobotDataset("local/fardp-export", root=exported / "lerobot", video_backend="pyav",
                                    delta_timestamps={"observation.wrench": [-2 / 30, -1 / 30, 0.0],
                                                      "observation.images.wrist": [-0.1, 0.0]})
    item = history[second["dataset_from_index"] + 40]
    assert tuple(item["observation.wrench"].shape) == (3, 6) and tuple(item["observation.images.wrist"].shape) == (2, 3, 32, 32)
    np.testing.assert_allclose(item["observation.wrench"][-1].numpy(), ds[second["dataset_from_index"] + 40]["observation.wrench"].numpy())
