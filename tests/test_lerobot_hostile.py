"""Issue 43: ``fardp import lerobot`` of a dataset written to do harm. A frame bomb (3 million frames in a small
zstd parquet) is refused from the parquet footers before a page is decoded; an episode name that is a path
is refused instead of losing the episode; a ``video_path`` that leads outside the dataset (``..``, an absolute
path, a symbolic link, a device or a FIFO) is never opened; a frame rate that is no rate and attributes that are
not JSON get an error naming the file and the field. Nothing is left behind at ``--out``."""
from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pyarrow", reason="the [lerobot] extra is not installed (pip install -e '.[lerobot]')")
pytest.importorskip("av", reason="the [lerobot] extra is not installed (pip install -e '.[lerobot]')")

import pyarrow as pa  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402

from fardp.cli import main as cli_main  # noqa: E402
from fardp.data.episodes import EpisodeDataset  # noqa: E402
from fardp.data.lerobot import export_lerobot  # noqa: E402
from fardp.data.synthetic import write_two_mode_dataset  # noqa: E402

EPISODES = "meta/episodes/chunk-000/file-000.parquet"
DATA = "data/chunk-000/file-000.parquet"
CAMERA = "observation.images.wrist"


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    d = tmp_path_factory.mktemp("lerobot-hostile")
    write_two_mode_dataset(d / "demos.zarr", episodes=4, seconds=1.0, image_size=32)
    export_lerobot(d / "demos.zarr", d / "lerobot")
    return d / "lerobot"


@pytest.fixture
def ds(base, tmp_path):
    shutil.copytree(base, tmp_path / "ds")
    return tmp_path / "ds"


def _import(ds, tmp_path, capsys, *extra) -> tuple[int, str]:
    rc = cli_main(["import", "lerobot", str(ds), "--out", str(tmp_path / "out.zarr"), *extra])
    out = capsys.readouterr()
    assert "Traceback" not in out.err
    assert rc == 0 or not (tmp_path / "out.zarr").exists()  # nothing half-imported
    return rc, out.err


def _edit_episodes(ds, edit) -> None:
    table = pq.read_table(ds / EPISODES)
    rows = table.to_pylist()
    edit(rows)
    pq.write_table(pa.Table.from_pylist(rows, schema=table.schema), ds / EPISODES)


def _edit_info(ds, **values) -> None:
    info = json.loads((ds / "meta/info.json").read_text())
    (ds / "meta/info.json").write_text(json.dumps({**info, **values}))


def test_the_untouched_dataset_imports(ds, tmp_path, capsys):
    assert _import(ds, tmp_path, capsys) == (0, "")
    assert len(EpisodeDataset(tmp_path / "out.zarr").names) == 4


def test_a_frame_bomb_is_refused_from_the_footers_before_a_page_is_decoded(ds, tmp_path, capsys, monkeypatch):
    n = 3_000_000
    zeros = lambda width: pa.FixedSizeListArray.from_arrays(pa.array(np.zeros(n * width, np.float32)), width)  # noqa: E731
    table = pa.table({"episode_index": np.zeros(n, np.int64), "frame_index": np.arange(n, dtype=np.int64),
                      "timestamp": (np.arange(n) / 30).astype(np.float32), "observation.wrench": zeros(6),
                      "observation.state": zeros(7), "action": zeros(7)})
    pq.write_table(table, ds / DATA, compression="zstd")
    del table
    read = []
    real_read_table = pq.read_table
    monkeypatch.setattr(pq, "read_table", lambda path, *a, **k: read.append(str(path)) or real_read_table(path, *a, **k))
    start = time.monotonic()
    rc, err = _import(ds, tmp_path, capsys)
    assert rc == 2 and "3,000,000 rows" in err and "--max-frames" in err, err
    assert time.monotonic() - start < 5
    assert not any(p.endswith(DATA) for p in read)  # refused from the footer: no frame was decoded
    # an operator who means it raises the limit, and the same check then lets the count through
    rc, err = _import(ds, tmp_path, capsys, "--max-frames", "4000000", "--max-data-mb", "1")
    assert rc == 2 and "MiB" in err and "--max-data-mb" in err, err


@pytest.mark.parametrize("name", ["/tmp/evil", "../outside", "a/b", "..", "ep 1", "ep_000000"])
def test_an_episode_name_that_is_a_path_or_taken_is_refused(ds, tmp_path, capsys, name):
    def rename(rows):
        rows[2]["fardp/episode"] = name  # ep_000000 is the first episode's own name
    _edit_episodes(ds, rename)
    rc, err = _import(ds, tmp_path, capsys)
    assert rc == 2 and "episode 2" in err and "fardp/episode" in err and repr(name) in err, err


def _video(ds, episode=0) -> str:
    return f"videos/{CAMERA}/chunk-000/file-{episode:03d}.mp4"


@pytest.mark.parametrize("how", ["dotdot", "absolute", "symlink", "device", "fifo", "attribute"])
def test_a_video_path_that_leads_outside_the_dataset_is_never_opened(ds, tmp_path, capsys, how, monkeypatch):
    import fardp.data.lerobot.reader as reader

    outside = tmp_path / "elsewhere"
    outside.mkdir()
    shutil.copy(ds / _video(ds), outside / "stolen.mp4")  # a readable video: the import would succeed
    opened, real_decode = [], reader.decode_video
    monkeypatch.setattr(reader, "decode_video", lambda path, *a: opened.append(path) or real_decode(path, *a))
    if how == "dotdot":
        _edit_info(ds, video_path="../elsewhere/stolen.mp4")
    elif how == "absolute":
        _edit_info(ds, video_path=str(outside / "stolen.mp4"))
    elif how == "symlink":
        (ds / _video(ds)).unlink()
        (ds / _video(ds)).symlink_to(outside / "stolen.mp4")
    elif how == "device":
        _edit_info(ds, video_path="/dev/zero")
    elif how == "fifo":
        (ds / _video(ds)).unlink()
        os.mkfifo(ds / _video(ds))  # opening it would wait forever for a writer
    else:
        _edit_info(ds, video_path="videos/{video_key.__class__}/x.mp4")
    rc, err = _import(ds, tmp_path, capsys)
    assert rc == 2 and all(Path(p).resolve().is_relative_to(ds.resolve()) for p in opened), (err, opened)
    expected = {"attribute": "may only use", "fifo": "not a regular file"}.get(how, "outside the dataset")
    assert expected in err, err


@pytest.mark.parametrize("fps", [0, -30, float("nan"), 1e308, "30", True, None])
def test_a_frame_rate_that_is_no_rate_is_refused(ds, tmp_path, capsys, fps):
    _edit_info(ds, fps=fps)
    rc, err = _import(ds, tmp_path, capsys)
    assert rc == 2 and "meta/info.json: fps" in err and "not a frame rate" in err, err


@pytest.mark.parametrize("attrs, expected", [("{not json", "not valid JSON"), ("[1, 2]", "expected a JSON object"),
                                             ('"text"', "expected a JSON object")])
def test_episode_attributes_that_are_not_a_json_object_name_the_file_and_column(ds, tmp_path, capsys, attrs,
                                                                                 expected):
    def spoil(rows):
        rows[1]["fardp/attrs"] = attrs
    _edit_episodes(ds, spoil)
    rc, err = _import(ds, tmp_path, capsys)
    assert rc == 2 and EPISODES.rsplit("/", 2)[0] in err and "episode 1" in err and "fardp/attrs" in err, err
    assert expected in err, err


@pytest.mark.parametrize("path, text", [("meta/info.json", "{"), ("meta/fardp.json", "nope"),
                                        ("meta/fardp.json", '{"fields": ["wrench"]}'),
                                        ("meta/fardp.json", '{"fields": {"observation.nothing": "wrench"}}')])
def test_metadata_that_is_not_what_it_should_be_names_the_file(ds, tmp_path, capsys, path, text):
    (ds / path).write_text(text)
    rc, err = _import(ds, tmp_path, capsys)
    assert rc == 2 and path in err, err


def test_a_data_file_that_links_outside_the_dataset_is_refused(ds, tmp_path, capsys):
    outside = tmp_path / "other.parquet"
    shutil.copy(ds / DATA, outside)
    (ds / DATA).unlink()
    (ds / DATA).symlink_to(outside)
    rc, err = _import(ds, tmp_path, capsys)
    assert rc == 2 and "outside the dataset" in err, err
