"""Sim demos and robot recordings -> LeRobot v3.0 -> fardp give the same episodes back.

The stated tolerance (docs/lerobot.md): episode names and attributes exactly; the 10 Hz held streams
at their own sample times, object poses exactly and camera frames within AV1's error; the 30 Hz
streams on the 30 Hz frame clock, equal to the originals interpolated there (float32), which moves the
TCP by well under a millimetre against the raw samples. Also: LeRobot's layout, and --map / refusals.
"""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

pytest.importorskip("pyarrow", reason="the [lerobot] extra is not installed (pip install -e '.[lerobot]')")
pytest.importorskip("av", reason="the [lerobot] extra is not installed (pip install -e '.[lerobot]')")

import pyarrow.parquet as pq  # noqa: E402

from fardp.cli import main as cli_main  # noqa: E402
from fardp.data.episodes import EpisodeDataset  # noqa: E402
from fardp.data.lerobot import export_lerobot  # noqa: E402
from fardp.data.lerobot.frame_clock import interpolate  # noqa: E402

INTERPOLATED = ("wrench", "tcp_pose", "tcp_target")
HELD = ("lowdim", "rgb_wrist", "rgb_third")


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    d = tmp_path_factory.mktemp("lerobot-sim")
    assert cli_main(["demos", "--task", "dual_button_press", "--episodes", "2", "--out", str(d / "demos.zarr"),
                     "--cameras", "--image-size", "32", "--workers", "1", "--no-progress"]) == 0
    assert cli_main(["export", "lerobot", "--data", str(d / "demos.zarr"), "--out", str(d / "lerobot")]) == 0
    assert cli_main(["import", "lerobot", str(d / "lerobot"), "--out", str(d / "back.zarr")]) == 0
    return d


def assert_same_episodes(original: EpisodeDataset, back: EpisodeDataset, streams=INTERPOLATED + HELD):
    assert back.names == original.names
    assert {k: v for k, v in back.attrs.items()} == original.attrs
    for name in original.names:
        a, b = original.load(name), back.load(name)
        assert b.attrs == a.attrs
        assert set(b.streams) == set(a.streams) >= set(s for s in streams if s in a.streams)
        for s in a.streams:
            assert b[s].rate_hz == a[s].rate_hz, s
        t0, t_last = b["wrench"].t[0], b["wrench"].t[-1]
        for s in (x for x in HELD if x in a.streams):
            # The frames span the time every stream covers; a held sample stamped after the last 30 Hz sample
            # (a real clock's stray camera frame at the very end) is not in any frame.
            keep = (a[s].t <= t_last + 1e-4) & (a[s].t >= a[s].t[a[s].t <= t0 + 1e-4][-1])
            assert np.sum(~keep) <= 1, f"{s}: {np.sum(~keep)} samples outside the frames"
            np.testing.assert_allclose(b[s].t, a[s].t[keep], atol=1e-9, err_msg=s)  # their own sample times
            if s == "lowdim":
                np.testing.assert_array_equal(b[s].data, a[s].data[keep])
            else:
                err = np.abs(b[s].data.astype(float) - a[s].data[keep])
                assert err.mean() < 8, f"{name} {s}: mean error {err.mean():.1f} levels"  # AV1 (crf 30) at 32 px
        assert t0 == max(a[x].t[0] for x in a.streams)
        for s in INTERPOLATED:
            k = np.arange(len(b[s].t))
            np.testing.assert_allclose(b[s].t, t0 + k / 30, atol=1e-9, err_msg=s)  # the frame clock
            assert abs(b[s].t[-1] - a[s].t[-1]) <= 1 / 30 + 1e-9, s  # nothing cut off at the end
            on_clock = interpolate(a[s].t, a[s].data, b[s].t, quaternion_at=3 if s != "wrench" else None)
            np.testing.assert_allclose(b[s].data, on_clock, atol=1e-5, err_msg=s)
        inside = (a["tcp_pose"].t >= b["tcp_pose"].t[0]) & (a["tcp_pose"].t <= b["tcp_pose"].t[-1])
        raw = interpolate(b["tcp_pose"].t, b["tcp_pose"].data, a["tcp_pose"].t[inside], quaternion_at=3)
        assert np.abs(raw[:, :3] - a["tcp_pose"].data[inside, :3]).max() < 1e-3  # < 1 mm from the raw samples


def test_sim_demos_come_back_as_the_same_episodes(sim):
    assert_same_episodes(EpisodeDataset(sim / "demos.zarr"), EpisodeDataset(sim / "back.zarr"))


def test_the_export_is_lerobots_layout_with_the_episode_metadata(sim):
    import av

    root = sim / "lerobot"
    info = json.loads((root / "meta/info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 30 and info["total_episodes"] == 2
    assert info["features"]["observation.images.wrist"]["dtype"] == "video"
    assert info["features"]["observation.state"]["names"] == ["x", "y", "z", "qw", "qx", "qy", "qz"]
    episodes = pq.read_table(root / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    source = EpisodeDataset(sim / "demos.zarr")
    frames = pq.read_table(root / "data/chunk-000/file-000.parquet")
    assert frames.num_rows == info["total_frames"] == sum(e["length"] for e in episodes)
    for row, name in zip(episodes, source.names):
        attrs = source.load(name, streams=()).attrs
        assert row["tasks"] == ["dual_button_press"]
        assert (row["lane"], row["success"], row["seed"]) == (attrs["lane"], attrs["success"], attrs["seed"])
        assert row["params/button_stiffness"] == attrs["params"]["button_stiffness"]
        ts = np.array(frames.column("timestamp").to_pylist())[row["dataset_from_index"]:row["dataset_to_index"]]
        np.testing.assert_allclose(ts, np.arange(row["length"]) / 30, atol=1e-5)
        video = root / info["video_path"].format(video_key="observation.images.wrist",
                                                 chunk_index=row["videos/observation.images.wrist/chunk_index"],
                                                 file_index=row["videos/observation.images.wrist/file_index"])
        with av.open(str(video)) as c:
            assert c.streams.video[0].codec_context.name in ("libdav1d", "libaom-av1", "av1")
            assert sum(1 for _ in c.decode(video=0)) == row["length"]  # one video frame per data frame
    stats = json.loads((root / "meta/stats.json").read_text())
    assert stats["observation.wrench"]["count"] == [info["total_frames"]]
    assert np.array(stats["observation.images.wrist"]["mean"]).shape == (3, 1, 1)
    assert set(stats["action"]) == {"min", "max", "mean", "std", "count", "q01", "q10", "q50", "q90", "q99"}
    wrench = np.array(frames.column("observation.wrench").to_pylist())
    np.testing.assert_allclose(stats["observation.wrench"]["mean"], wrench.mean(0), atol=1e-5)
    np.testing.assert_allclose(stats["observation.wrench"]["std"], wrench.std(0), atol=1e-5)


def test_a_robot_recording_from_collect_exports_the_same_way(tmp_path):
    assert cli_main(["collect", "--robot", "sim", "--task", "dual_button_press", "--episodes", "1", "--yes",
                     "--out", str(tmp_path / "real.zarr"), "--seconds", "12"]) == 0
    assert cli_main(["export", "lerobot", "--data", str(tmp_path / "real.zarr"), "--out", str(tmp_path / "lr")]) == 0
    assert cli_main(["import", "lerobot", str(tmp_path / "lr"), "--out", str(tmp_path / "back.zarr")]) == 0
    original, back = EpisodeDataset(tmp_path / "real.zarr"), EpisodeDataset(tmp_path / "back.zarr")
    assert original.load(original.names[0]).attrs["source"] == "real"
    assert_same_episodes(original, back)  # jittered real-clock stamps: held streams keep them exactly


@pytest.fixture()
def foreign(sim, tmp_path):
    """A LeRobot dataset written elsewhere: its own feature names, no fardp metadata."""
    keys = {"wrench": "observation.force", "tcp_pose": "observation.ee_pose", "tcp_target": "action.ee_pose"}
    root = tmp_path / "foreign"
    export_lerobot(sim / "demos.zarr", root, keys=keys)
    (root / "meta/fardp.json").unlink()
    path = root / "meta/episodes/chunk-000/file-000.parquet"
    table = pq.read_table(path)
    pq.write_table(table.select([c for c in table.column_names if not c.startswith("fardp/")]), path)
    return root


def test_map_names_the_wrench_pose_and_action_of_a_foreign_dataset(foreign, tmp_path):
    rc = cli_main(["import", "lerobot", str(foreign), "--out", str(tmp_path / "arm.zarr"),
                   "--map", "observation.force=wrench", "observation.ee_pose=tcp_pose", "--map", "action.ee_pose=tcp_target"])
    assert rc == 0
    arm = EpisodeDataset(tmp_path / "arm.zarr")
    assert arm.task == "dual_button_press" and arm.attrs["source"] == "lerobot"
    ep = arm.load(arm.names[0])
    assert {"wrench", "tcp_pose", "tcp_target", "lowdim", "rgb_wrist", "rgb_third"} <= set(ep.streams)
    # Without fardp's metadata the 30 Hz streams come at the dataset's fps, and the cameras at fardp's 10 Hz
    # observation rate (its observation steps are camera frames): every third frame.
    assert ep["wrench"].rate_hz == 30.0 and np.allclose(np.diff(ep["wrench"].t), 1 / 30)
    assert ep["rgb_wrist"].rate_hz == 10.0 and np.allclose(np.diff(ep["rgb_wrist"].t), 0.1)
    assert np.all(np.abs(np.linalg.norm(ep["tcp_pose"].data[:, 3:], axis=1) - 1) < 1e-5)


def test_a_dataset_without_a_wrench_is_refused(foreign, tmp_path, capsys):
    rc = cli_main(["import", "lerobot", str(foreign), "--out", str(tmp_path / "x.zarr"),
                   "--map", "observation.ee_pose=tcp_pose", "action.ee_pose=tcp_target"])
    err = capsys.readouterr().err
    assert rc == 2 and "FA-RDP needs a wrench" in err and "--map KEY=wrench" in err and "observation.force" in err
    assert not (tmp_path / "x.zarr").exists()


def test_bad_maps_and_folders_are_refused_with_what_to_change(foreign, sim, tmp_path, capsys):
    assert cli_main(["import", "lerobot", str(foreign), "--out", str(tmp_path / "a.zarr"),
                     "--map", "observation.force=force"]) == 2
    assert "'force' is not a fardp stream" in capsys.readouterr().err
    assert cli_main(["import", "lerobot", str(foreign), "--out", str(tmp_path / "a.zarr"),
                     "--map", "observation.lowdim=wrench"]) == 2
    assert "cannot be the wrench" in capsys.readouterr().err
    assert cli_main(["import", "lerobot", str(tmp_path), "--out", str(tmp_path / "a.zarr")]) == 2
    assert "not a local LeRobot dataset" in capsys.readouterr().err
    assert cli_main(["export", "lerobot", "--data", str(sim / "demos.zarr"), "--out", str(sim / "lerobot")]) == 2
    assert "not empty" in capsys.readouterr().err
    old = tmp_path / "v21"
    shutil.copytree(foreign, old)
    info = json.loads((old / "meta/info.json").read_text())
    (old / "meta/info.json").write_text(json.dumps({**info, "codebase_version": "v2.1"}))
    assert cli_main(["import", "lerobot", str(old), "--out", str(tmp_path / "a.zarr")]) == 2
    assert "v2.1" in capsys.readouterr().err


def test_cameras_stored_as_images_are_read_too(foreign, tmp_path):
    """LeRobot datasets recorded with use_videos=False keep each frame as a PNG in the parquet."""
    import io

    import pyarrow as pa
    from PIL import Image

    from fardp.data.lerobot.video import decode_video

    key = "observation.images.wrist"
    info = json.loads((foreign / "meta/info.json").read_text())
    episodes = pq.read_table(foreign / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    data_path = foreign / "data/chunk-000/file-000.parquet"
    frames = pq.read_table(data_path)
    pngs = []
    for row in episodes:
        video = foreign / info["video_path"].format(video_key=key, chunk_index=0, file_index=row["episode_index"])
        for img in decode_video(video, 0.0, row["length"], 30):
            buf = io.BytesIO()
            Image.fromarray(img).save(buf, format="PNG")
            pngs.append({"bytes": buf.getvalue(), "path": None})
    frames = frames.append_column(key, pa.array(pngs, pa.struct([("bytes", pa.binary()), ("path", pa.string())])))
    pq.write_table(frames, data_path)
    info["features"][key] = {"dtype": "image", "shape": info["features"][key]["shape"], "names": ["height", "width", "channels"]}
    (foreign / "meta/info.json").write_text(json.dumps(info))
    shutil.rmtree(foreign / "videos" / key)
    assert cli_main(["import", "lerobot", str(foreign), "--out", str(tmp_path / "img.zarr"),
                     "--map", "observation.force=wrench", "observation.ee_pose=tcp_pose", "action.ee_pose=tcp_target"]) == 0
    ep = EpisodeDataset(tmp_path / "img.zarr").load("ep_000000")
    assert ep["rgb_wrist"].data.shape[1:] == tuple(info["features"][key]["shape"]) and ep["rgb_wrist"].rate_hz == 10
    np.testing.assert_array_equal(ep["rgb_wrist"].data[0], np.asarray(Image.open(io.BytesIO(pngs[0]["bytes"]))))


def test_export_and_import_never_open_a_connection(sim, tmp_path, monkeypatch):
    """Local folders only: no hub, no network, at run time."""
    import socket

    def refuse(*args, **kwargs):
        raise AssertionError(f"a network connection was attempted: {args}")

    monkeypatch.setattr(socket.socket, "connect", refuse)
    monkeypatch.setattr(socket, "create_connection", refuse)
    assert cli_main(["export", "lerobot", "--data", str(sim / "demos.zarr"), "--out", str(tmp_path / "lr")]) == 0
    assert cli_main(["import", "lerobot", str(tmp_path / "lr"), "--out", str(tmp_path / "back.zarr")]) == 0
