"""``fardp collect --robot sim``: the scripted demonstrator, driven through the real-clock runtime like an
operator, gives a successful episode in the dataset format training reads."""
from __future__ import annotations

import numpy as np

from fardp.cli import main as cli_main
from fardp.data.episodes import EpisodeDataset


def test_collect_sim_writes_an_episode(tmp_path):
    out = tmp_path / "demos.zarr"
    rc = cli_main(["collect", "--robot", "sim", "--task", "dual_button_press", "--episodes", "1", "--yes",
                   "--out", str(out), "--seconds", "12"])
    assert rc == 0
    ds = EpisodeDataset(out)
    assert len(ds) == 1 and ds.task == "dual_button_press"
    ep = ds.load(ds.names[0])
    assert ep.attrs["success"] and ep.attrs["source"] == "real" and ep.attrs["teacher"] == "scripted"
    for s in ("wrench", "tcp_pose", "tcp_target", "lowdim"):
        assert np.all(np.diff(ep[s].t) > 0)
    assert abs(np.median(np.diff(ep["wrench"].t)) - 1 / 30) < 0.005
    assert abs(np.median(np.diff(ep["lowdim"].t)) - 0.1) < 0.015


def test_collect_refuses_scripted_on_flexiv(tmp_path, capsys):
    import pytest

    with pytest.raises(SystemExit, match="scripted needs --robot sim"):
        cli_main(["collect", "--robot", "flexiv", "--serial", "x", "--source", "scripted", "--task",
                  "dual_button_press", "--out", str(tmp_path / "d.zarr")])
