"""``fardp-lab token`` and ``import-results`` find the lab as ``up`` does (``--data-dir``, else ``FARDP_DATA_DIR``,
else ``./.lab``) and, where there is none, fail in one line naming the folder they looked in, creating nothing
(issue 47: ``token`` printed a 60-line traceback, ``import-results`` made a new ``./.lab``). ``up --viewer-port``."""
from __future__ import annotations

from pathlib import Path

import pytest

from backend.cli import main

REPO = Path(__file__).resolve().parents[2]
DEMO = REPO / "benchmarks" / "studies" / "results" / "protocol_v2_switch_demo" / "dual_switch_toggle" / "fardp.jsonl"


@pytest.fixture(autouse=True)
def _clean_env(monkeypatch, tmp_path):
    """No lab settings from outside; the commands run in an empty folder (the default ./.lab is there)."""
    for name in ("FARDP_DATA_DIR", "FARDP_DATABASE_URL", "FARDP_VIEWER_PORT"):
        monkeypatch.setenv(name, "")  # recorded, so that what the commands set (--data-dir) is undone after
        monkeypatch.delenv(name)
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    yield
    from backend.settings import get_settings

    get_settings.cache_clear()


def _one_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    return lines[0]


def test_without_a_lab_both_fail_in_one_line_naming_the_default_folder_and_create_nothing(tmp_path, capsys):
    assert main(["token", "alice"]) == 2
    line = _one_line(capsys.readouterr().err)
    assert line.startswith("fardp-lab token: no lab in ") and str(tmp_path / "work" / ".lab") in line, line
    assert "default ./.lab" in line and "Traceback" not in line
    assert main(["import-results", str(DEMO)]) == 2
    line = _one_line(capsys.readouterr().err)
    assert str(tmp_path / "work" / ".lab") in line and "--create" in line, line
    assert list((tmp_path / "work").iterdir()) == []  # no ./.lab, no admin token written


def test_an_empty_folder_named_by_the_environment_is_named_and_left_as_it_was(tmp_path, monkeypatch, capsys):
    empty = tmp_path / "elsewhere"
    empty.mkdir()
    monkeypatch.setenv("FARDP_DATA_DIR", str(empty))
    assert main(["token", "alice"]) == 2
    line = _one_line(capsys.readouterr().err)
    assert str(empty) in line and "FARDP_DATA_DIR" in line, line
    assert list(empty.iterdir()) == []


def test_they_find_the_lab_of_the_environment_and_of_the_default_folder(tmp_path, monkeypatch, capsys):
    lab = tmp_path / "lab"
    assert main(["migrate", "--data-dir", str(lab)]) == 0  # what up does first
    from backend.settings import get_settings

    monkeypatch.delenv("FARDP_DATA_DIR", raising=False)  # --data-dir above set it for the process
    get_settings.cache_clear()
    capsys.readouterr()
    monkeypatch.setenv("FARDP_DATA_DIR", str(lab))
    assert main(["token", "alice", "--role", "annotator"]) == 0
    out = capsys.readouterr()
    assert out.out.strip().startswith("fardp_") and "created user 'alice'" in out.err
    assert main(["import-results", str(DEMO), "--experiment", "demo"]) == 0
    assert "experiment 'demo'" in capsys.readouterr().out
    assert not (tmp_path / "work" / ".lab").exists()

    monkeypatch.delenv("FARDP_DATA_DIR")  # the default: ./.lab of the folder the command runs in
    get_settings.cache_clear()
    monkeypatch.chdir(tmp_path)
    lab.rename(tmp_path / ".lab")
    assert main(["token", "alice"]) == 0
    assert "existing user 'alice', role annotator" in capsys.readouterr().err


def test_import_results_makes_a_new_lab_only_when_asked(tmp_path, capsys):
    target = tmp_path / "new-lab"
    assert main(["import-results", str(DEMO), "--data-dir", str(target)]) == 2
    assert not target.exists()
    capsys.readouterr()
    assert main(["import-results", str(DEMO), "--data-dir", str(target), "--create"]) == 0
    assert (target / "lab.sqlite").exists() and "admin token" in capsys.readouterr().err


def test_up_takes_the_viewer_port(tmp_path, monkeypatch, capsys):
    import backend.cli as cli
    import backend.supervisor

    started = {}

    class Supervisor:  # records what up would start, and ends at once (a child "keeps dying")
        def __init__(self, cmds):
            started.update(cmds)

        def start(self):
            pass

        def poll(self):
            return False

        def stop(self, grace_s):
            pass

    monkeypatch.setattr(backend.supervisor, "Supervisor", Supervisor)
    monkeypatch.setattr(cli, "prepare", lambda settings: None)
    assert main(["up", "--data-dir", str(tmp_path / "lab"), "--viewer-port", "9123", "--no-worker"]) == 1
    viewer = started["viewer"]
    assert viewer[viewer.index("--port") + 1] == "9123"
    assert "viewer http://127.0.0.1:9123" in capsys.readouterr().out


def test_fardp_lab_stops_quietly_when_its_reader_goes_away(tmp_path):
    """`fardp-lab campaign status X | head -1`: the rest of the output goes nowhere, with no traceback."""
    import subprocess
    import sys

    code = ("import sys; from backend import cli\n"
            "def talk(argv=None):\n"
            "    for i in range(200000):\n"
            "        print('cell', i)\n"
            "    return 0\n"
            "cli.main = talk\n"
            "sys.exit(cli.console_main())\n")
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert p.stdout.readline() == b"cell 0\n"
    p.stdout.close()  # as head does after its line
    err = p.stderr.read().decode()
    assert p.wait(30) == 0 and "Traceback" not in err, err
