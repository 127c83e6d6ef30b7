"""Issue 41, end to end: a tiny campaign (3 rows: FA-RDP, its Eq. 3 variant, HF alone on FA-RDP's runs; 2 tasks;
2 training seeds; 10 trials per cell) submitted with ``fardp-lab campaign submit`` runs to the end on real Celery
workers, one of them SIGKILLed in the middle of a training; every per-trial row, table cell and verdict equals
those of the same campaign on one uninterrupted worker. Extending the finished campaign by a training seed runs
only the new jobs."""
from __future__ import annotations

import contextlib
import io
import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from backend.cli import main

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
SPEC = textwrap.dedent("""
    name: tiny
    protocol: v2
    preset: tiny
    tasks: [dual_button_press, dual_switch_toggle]
    overrides: [demos.episodes=4, stage1.optim.steps=150, stage1.optim.ckpt_every=20, stage2.optim.steps=10,
                stage3.optim.steps=10]
    rows:
      fardp: {method: fardp}
      fardp_eq3: {method: fardp, label: "FA-RDP, Eq. 3 loss", overrides: [model.diffusion.loss_weighting=eps]}
      hf_alone: {method: hf_alone, shares: fardp}
    train_seeds: [0, 1]
    blocks:
      final: {start: 30000, trials: 10}
    calibration: {taus: [3.5], trials: 2}
    float16_rows: [fardp]
""")
FAST = {"FARDP_HEARTBEAT_INTERVAL_S": "0.5", "FARDP_HEARTBEAT_TIMEOUT_S": "4", "FARDP_REAPER_INTERVAL_S": "1",
        "FARDP_PROGRESS_FLUSH_S": "0.2"}

pytestmark = pytest.mark.slow


class Lab:
    """One lab folder, its workers (real Celery processes) and its CLI. The CLI runs in this process
    (``backend.cli.main``, what the ``fardp-lab`` command calls): as a subprocess every call paid ~3 s of CPU for
    its imports (torch, scipy), and the status polls alone took more than half of the test's CPU, beside the
    worker on the same core."""

    def __init__(self, tmp: Path, name: str, monkeypatch):
        self.dir = tmp / name
        self.env = {k: v for k, v in os.environ.items() if not k.startswith("FARDP_")}
        self.env.update(PYTHONPATH=f"{ROOT}{os.pathsep}{HERE}", FARDP_DATA_DIR=str(self.dir), **FAST)
        self.monkeypatch = monkeypatch
        self.workers: list[subprocess.Popen] = []
        self.killed = False
        self.spec = tmp / f"{name}.yaml"
        self.spec.write_text(SPEC)

    def cli(self, *args) -> str:
        """``fardp-lab <args> --data-dir <lab>`` with the workers' environment; its stdout."""
        for k in [k for k in os.environ if k.startswith("FARDP_")]:
            self.monkeypatch.delenv(k)
        for k, v in FAST.items():
            self.monkeypatch.setenv(k, v)
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            rc = main([*args, "--data-dir", str(self.dir)])
        assert rc == 0, buf.getvalue()
        return buf.getvalue()

    def worker(self) -> subprocess.Popen:
        log = open(self.dir / "worker.log", "ab")
        p = subprocess.Popen([sys.executable, str(HERE / "lab_worker.py")], env=self.env, cwd=ROOT, stdout=log,
                             stderr=subprocess.STDOUT, start_new_session=True)
        self.workers.append(p)
        return p

    def reap(self) -> None:
        """One pass of the API's reaper: requeue the jobs of dead workers, resend the outbox, advance."""
        self.cli("reap")

    def status(self) -> dict:
        return json.loads(self.cli("campaign", "status", "tiny", "--json"))

    def kill_first_worker(self) -> None:
        os.killpg(self.workers[0].pid, signal.SIGKILL)  # mid-training
        self.workers[0].wait(10)
        self.killed = True
        time.sleep(5)  # past the heartbeat timeout: the reaper requeues it for the next worker
        self.reap()
        self.worker()

    def stop(self) -> None:
        for p in self.workers:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(10)

    def rows(self) -> list[dict]:
        keep = ("row", "task", "train_seed", "block", "seed", "outcome", "failure_category", "lane", "duration_s", "tau")
        rows = [json.loads(line) for line in self.cli("campaign", "export", "tiny").splitlines()]
        return sorted(({k: r[k] for k in keep} for r in rows), key=lambda r: (r["row"], r["task"], r["train_seed"],
                                                                            r["seed"]))


def run_to_end(*labs: Lab, kill_when=None, timeout_s=1800) -> None:
    """Poll the labs (each look advances its campaign) until all have finished; the first lab's first worker is
    SIGKILLed once ``kill_when(status)`` holds. The labs run side by side: on one core that costs nothing, on more
    it halves the wait."""
    deadline = time.monotonic() + timeout_s
    running = list(labs)
    while time.monotonic() < deadline:
        for lab in list(running):
            st = lab.status()
            if st["status"] == "finished":
                running.remove(lab)
                continue
            bad = [c for c in st["cells"] if c["state"] in ("failed", "lost", "cancelled")]
            assert not bad, f"{bad[:3]}\n" + (lab.dir / "worker.log").read_text()[-3000:]
            if kill_when is not None and lab is labs[0] and not lab.killed and kill_when(st):
                lab.kill_first_worker()
        if not running:
            return
        time.sleep(1)
    raise AssertionError("campaign did not finish: " + "\n".join(
        json.dumps(lab.status())[:3000] + "\n" + (lab.dir / "worker.log").read_text()[-3000:] for lab in running))


def _training_mid_stage(st: dict) -> bool:
    """A cell's training is past its first checkpoint ("training: running stage1 step 40, 27% of stage1, ...")."""
    steps = (re.search(r"stage1 step (\d+)", c["detail"]) for c in st["cells"] if c["state"] == "training")
    return any(m is not None and int(m.group(1)) >= 20 for m in steps)


@pytest.fixture
def labs(tmp_path, monkeypatch):
    from backend.settings import get_settings

    made = []

    def make(name):
        lab = Lab(tmp_path, name, monkeypatch)
        made.append(lab)
        return lab

    yield make
    for lab in made:
        lab.stop()
    get_settings.cache_clear()  # the CLI cached the last lab's settings: later tests must not see them


def test_a_tiny_campaign_survives_a_killed_worker_and_extends_by_a_training_seed(labs):
    killed, calm = labs("killed"), labs("calm")
    for lab in (killed, calm):
        assert "2 job(s) queued" in lab.cli("campaign", "submit", str(lab.spec))
        lab.worker()
    run_to_end(killed, calm, kill_when=_training_mid_stage)
    assert killed.killed  # the worker died mid-training: what follows compares a requeued run with a calm one
    rows = killed.rows()
    assert len(rows) == 3 * 2 * 2 * 10 and rows == calm.rows()
    cells = [json.loads(line) for line in killed.cli("campaign", "tables", "tiny", "--json").splitlines()]
    assert {(c["row"], c["n"]) for c in cells} == {("fardp", 10), ("fardp_eq3", 10), ("hf_alone", 10)}
    assert len(cells) == 12 and cells == [json.loads(x) for x in calm.cli("campaign", "tables", "tiny", "--json").splitlines()]
    assert killed.cli("campaign", "verdicts", "tiny") == calm.cli("campaign", "verdicts", "tiny")
    # one more training seed: only its jobs (two trainings per task, their calibrations and evals) run
    jobs_before = calm.status()["jobs"]
    calm.spec.write_text(SPEC.replace("train_seeds: [0, 1]", "train_seeds: [0, 1, 2]"))
    assert "4 job(s) queued" in calm.cli("campaign", "submit", str(calm.spec))  # the 4 trainings of seed 2
    run_to_end(calm)
    st = calm.status()
    assert st["jobs"] == jobs_before + 4 + 4 + 6  # trainings, calibrations (1 τ), evals of seed 2
    new = [r for r in calm.rows() if r["train_seed"] == 2]
    assert len(new) == 3 * 2 * 10 and [r for r in calm.rows() if r["train_seed"] != 2] == rows


def carry(src: "Lab", dst: "Lab", folder: Path) -> None:
    """``src``'s finished cells and networks as committable files, imported into the new lab ``dst``."""
    out = src.cli("campaign", "export-cells", "tiny", "--out", str(folder), "--weights")
    assert "import-results" in out
    assert "campaign 'tiny'" in dst.cli("import-results", str(folder), "--spec", str(src.spec), "--create")


def test_a_finished_campaign_carried_to_a_new_lab_as_files_is_the_same_campaign_and_its_networks_replay(labs):
    """The cells and weights a campaign exports (``fardp-lab campaign export-cells --weights``) are what a later
    lab needs: imported there, the spec submitted again makes no job, the tables and verdicts are the first lab's,
    and each exported network replays its cell's first trials with ``fardp eval --policy``."""
    from fardp.cli import main as fardp_main
    from fardp.eval.trial_rows import read_cell
    from fardp.records import load_trials

    first = labs("first")
    first.spec.write_text(SPEC.replace("tasks: [dual_button_press, dual_switch_toggle]", "tasks: [dual_button_press]")
                          .replace("train_seeds: [0, 1]", "train_seeds: [1]"))
    first.cli("campaign", "submit", str(first.spec))
    first.worker()
    run_to_end(first)
    folder = first.dir.parent / "carried"
    later = labs("later")
    later.spec.write_text(first.spec.read_text())
    carry(first, later, folder)
    cells = sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*.jsonl"))
    assert cells == [f"dual_button_press/{r}/train_seed_1/final.jsonl" for r in ("fardp", "fardp_eq3", "hf_alone")]
    assert "0 job(s) queued" in later.cli("campaign", "submit", str(later.spec))
    assert later.status()["status"] == "finished" and later.status()["counts"] == {"done": 3}
    assert later.cli("campaign", "tables", "tiny", "--json") == first.cli("campaign", "tables", "tiny", "--json")
    assert later.cli("campaign", "verdicts", "tiny") == first.cli("campaign", "verdicts", "tiny")
    header, rows = read_cell(folder / cells[0])
    assert header["train_seed"] == 1 and header["config"]["stage1"]["optim"]["seed"] == 1 and header["demos_hash"]
    assert header["commit"] and header["training_commit"] and header["tau"] == 3.5
    assert "training_carried_from" not in header  # trained in one lab from step 0
    assert all(r["row"] == "fardp" and r["train_seed"] == 1 for r in rows)
    weights = folder / "weights" / "dual_button_press"
    assert sorted(p.name for p in weights.iterdir()) == ["fardp", "fardp_eq3"]
    policy = weights / "fardp" / "train_seed_1"
    assert json.loads((policy / "calibration.json").read_text())["tau"] == 3.5
    source = json.loads((policy / "manifest.json").read_text())["source"]
    assert source["train_seed"] == 1 and source["training_commit"] and "train/fardp/dual_button_press/1" in source["run"]
    replay = first.dir.parent / "replay"
    assert fardp_main(["eval", "--policy", str(policy), "--task", "dual_button_press", "--trials", "2",
                       "--seed-start", "30000", "--out", str(replay), "--quiet"]) == 0
    again = sorted(load_trials(replay), key=lambda t: t.seed)
    assert [(t.seed, t.outcome == "success", t.failure_category, t.lane, round(t.duration_s, 6)) for t in again] == [
        (r["seed"], r["success"], r["failure_category"], r["lane"], round(r["duration_s"], 6)) for r in rows[:2]]


def _jobs(lab: "Lab") -> list[dict]:
    import sqlite3

    with sqlite3.connect(f"file:{lab.dir / 'lab.sqlite'}?mode=ro", uri=True) as c:
        rows = c.execute("select id, method, status, attempt, metrics_history, stages_json from "
                         "(select j.*, (select json_group_array(name) from job_stages s where s.job_id = j.id) "
                         "as stages_json from jobs j)").fetchall()
    return [{"id": i, "method": m, "status": st, "attempt": a, "history": json.loads(h or "[]"),
             "stages": json.loads(s)} for i, m, st, a, h, s in rows]


def test_an_unfinished_training_carried_to_a_new_lab_goes_on_from_its_checkpoint_and_ends_as_if_uninterrupted(labs):
    """A lab's worker stops gracefully in the middle of a training (it saves the current step and requeues the
    job); ``export-cells --unfinished`` writes that run as files to commit, a new lab imports them, and its job for
    that training goes on from the carried step instead of step 0. Its cells are then, trial for trial, those of
    the same campaign run to the end on one uninterrupted lab."""
    spec = (SPEC.replace("tasks: [dual_button_press, dual_switch_toggle]", "tasks: [dual_button_press]")
            .replace("train_seeds: [0, 1]", "train_seeds: [1]")
            .replace(next(line for line in SPEC.splitlines(keepends=True) if "fardp_eq3:" in line), ""))
    first, calm, later = labs("first"), labs("calm"), labs("later")
    for lab in (first, calm, later):
        lab.spec.write_text(spec)
    assert "fardp_eq3" not in spec  # two rows: FA-RDP and HF alone on its runs, one training
    for lab in (first, calm):
        lab.cli("campaign", "submit", str(lab.spec))
        lab.worker()
    deadline = time.monotonic() + 900
    while not _training_mid_stage(first.status()):
        assert time.monotonic() < deadline, (first.dir / "worker.log").read_text()[-3000:]
        time.sleep(0.5)
    os.kill(first.workers[0].pid, signal.SIGTERM)  # Celery's warm shutdown: the stage saves its current step
    first.workers[0].wait(120)
    training = next(j for j in _jobs(first) if "stage1" in j["stages"])
    assert training["status"] == "queued" and training["attempt"] == 2, training  # requeued to go on later

    folder = first.dir.parent / "carried"
    first.cli("campaign", "export-cells", "tiny", "--out", str(folder), "--unfinished")
    run = folder / "unfinished" / "dual_button_press" / "fardp" / "train_seed_1"
    manifest = json.loads((run / "carried.json").read_text())
    assert manifest["node"] == "train/fardp/dual_button_press/1" and manifest["stage"] == "stage1"
    assert manifest["step"] >= 20 and "stage1/stage1.pt" in manifest["files"]
    assert not any(p.startswith(("demos/", "config.yaml")) for p in manifest["files"])  # the next lab makes its own
    assert not list(folder.rglob("*.jsonl")) or all("unfinished" in p.parts for p in folder.rglob("*.jsonl"))

    out = later.cli("import-results", str(folder), "--spec", str(later.spec), "--create")
    assert f"goes on from stage1 step {manifest['step']}" in out
    later.cli("campaign", "submit", str(later.spec))
    later.worker()
    run_to_end(later, calm)
    resumed = next(j for j in _jobs(later) if "stage1" in j["stages"])
    steps = [h["step"] for h in resumed["history"] if h.get("stage") == "stage1"]
    assert steps and min(steps) > manifest["step"], steps  # it went on from the carried step, not from step 0
    assert later.rows() == calm.rows() and len(calm.rows()) == 2 * 10
    assert later.cli("campaign", "verdicts", "tiny") == calm.cli("campaign", "verdicts", "tiny")
    # the training has finished in the later lab: its export drops the carried folder for the cells and weights
    later.cli("campaign", "export-cells", "tiny", "--out", str(folder), "--weights", "--unfinished")
    assert not run.exists() and (folder / "weights" / "dual_button_press" / "fardp" / "train_seed_1").is_dir()
    # what the cells and weights record is what trained the network: the part trained in the first lab, named
    from fardp.eval.trial_rows import read_cell

    earlier = [{"stage": "stage1", "step": manifest["step"], "export_commit": manifest["source"]["export_commit"],
                "run": manifest["source"]["run"]}]
    for cell in ("fardp", "hf_alone"):
        header, _ = read_cell(folder / "dual_button_press" / cell / "train_seed_1" / "final.jsonl")
        assert header["training_carried_from"] == earlier and header["training_commit"], header
    source = json.loads((folder / "weights" / "dual_button_press" / "fardp" / "train_seed_1" / "manifest.json")
                        .read_text())["source"]
    assert source["training_carried_from"] == earlier and source["training_commit"]
    assert sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*.jsonl")) == [
        "dual_button_press/fardp/train_seed_1/final.jsonl", "dual_button_press/hf_alone/train_seed_1/final.jsonl"]
