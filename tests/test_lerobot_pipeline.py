"""A tiny FA-RDP pipeline trains on an imported LeRobot dataset (config ``demos.dataset``, which
`fardp pipeline --demos` and the dashboard's job form set) instead of simulating its demos."""
from __future__ import annotations

import json

import pytest

pytest.importorskip("pyarrow", reason="the [lerobot] extra is not installed (pip install -e '.[lerobot]')")
pytest.importorskip("av", reason="the [lerobot] extra is not installed (pip install -e '.[lerobot]')")

from fardp.cli import main as cli_main  # noqa: E402
from fardp.data.episodes import EpisodeDataset, EpisodeError  # noqa: E402
from fardp.pipeline import JobSpec, StageHooks, run_pipeline  # noqa: E402
from fardp import rundir  # noqa: E402


@pytest.fixture(scope="module")
def imported(tmp_path_factory):
    d = tmp_path_factory.mktemp("lerobot-pipe")
    assert cli_main(["demos", "--task", "dual_button_press", "--episodes", "4", "--preset", "tiny",
                     "--out", str(d / "sim.zarr"), "--workers", "1", "--no-progress"]) == 0
    assert cli_main(["export", "lerobot", "--data", str(d / "sim.zarr"), "--out", str(d / "lerobot")]) == 0
    assert cli_main(["import", "lerobot", str(d / "lerobot"), "--out", str(d / "imported.zarr")]) == 0
    return d / "imported.zarr"


def test_a_tiny_fardp_pipeline_trains_on_an_imported_dataset(imported, tmp_path):
    logs = []
    spec = JobSpec(task="dual_button_press", preset="tiny", overrides=[f"demos.dataset={imported}"],
                   stages=["demos", "stage1", "stage2", "stage3"])
    results = run_pipeline(spec, tmp_path, StageHooks(on_log=logs.append))
    assert results["demos"]["source"] == str(imported) and results["demos"]["episodes"] == 4
    assert "failed_attempts" not in results["demos"]  # nothing was simulated
    copy = EpisodeDataset(tmp_path / "demos" / "demos.zarr")
    assert copy.names == EpisodeDataset(imported).names
    stage1 = rundir.load(tmp_path / "stage1" / "stage1.pt")
    assert stage1["data_path"] == str(tmp_path / "demos" / "demos.zarr")
    assert stage1["episodes"] and set(stage1["episodes"]) <= set(copy.names)
    assert stage1["config"]["demos"]["dataset"] == str(imported)  # the checkpoint says what it trained on
    for stage in ("stage2", "stage3"):
        assert (tmp_path / stage / "DONE.json").exists()


def test_pipeline_demos_flag_and_a_missing_dataset(imported, tmp_path, capsys):
    out = tmp_path / "run"
    assert cli_main(["pipeline", "--task", "dual_button_press", "--config", "tiny", "--demos", str(imported),
                     "--out", str(out), "--stages", "demos"]) == 0
    assert f"demos.dataset={imported}" in json.loads((out / "spec.json").read_text())["overrides"]
    assert json.loads((out / "demos" / "DONE.json").read_text())["source"] == str(imported)
    with pytest.raises(EpisodeError, match="does not exist"):
        run_pipeline(JobSpec(task="dual_button_press", preset="tiny", stages=["demos"],
                             overrides=[f"demos.dataset={tmp_path / 'nope.zarr'}"]), tmp_path / "run2")
