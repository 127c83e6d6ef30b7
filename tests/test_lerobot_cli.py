"""The LeRobot commands explain themselves and say what to install when the extra is missing
(no pyarrow/PyAV needed to run this file)."""
from __future__ import annotations

import sys

import pytest

from fardp.cli import main as cli_main


@pytest.mark.parametrize("command, words", [
    ("export", ["30 Hz", "interpolated", "held", "lane", "Local folders only"]),
    ("import", ["--map KEY=FIELD", "without a wrench is refused", "10 Hz", "local folders only"]),
    ("pipeline", ["--demos", "demos.dataset"]),
])
def test_help_explains_the_command(command, words, capsys):
    with pytest.raises(SystemExit):
        cli_main([command, "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for w in words:
        assert w.lower() in text.lower(), f"fardp {command} --help does not say {w!r}"


def test_a_missing_extra_names_what_to_install(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "av", None)  # import av -> ImportError, as without the extra
    from fardp.data.synthetic import write_two_mode_dataset

    write_two_mode_dataset(tmp_path / "d.zarr", episodes=1)
    assert cli_main(["export", "lerobot", "--data", str(tmp_path / "d.zarr"), "--out", str(tmp_path / "lr")]) == 2
    assert "[lerobot] extra" in capsys.readouterr().err


def test_map_must_be_key_equals_field(tmp_path, capsys):
    with pytest.raises(SystemExit, match="is not KEY=FIELD"):
        cli_main(["import", "lerobot", str(tmp_path), "--out", str(tmp_path / "x.zarr"), "--map", "observation.force"])
