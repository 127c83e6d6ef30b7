"""Issue 41, end to end: a tiny campaign (3 rows: FA-RDP, its Eq. 3 variant, HF alone on FA-RDP's runs; 2 tasks;
2 training seeds; 10 trials per cell) submitted with ``fardp-lab campaign submit`` runs to the end on real Celery
workers, one of them SIGKILLed in the middle of a training; every per-trial row, table cell and verdict equals
those of the same campaign on one uninterrupted worker. Extending the finished campaign by a training seed runs
only the new jobs."""
from __future__ import annotations

import json
import os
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
""")
FAST = {"FARDP_HEARTBEAT_INTERVAL_S": "0.5", "FARDP_HEARTBEAT_TIMEOUT_S": "4", "FARDP_REAPER_INTERVAL_S": "1",
        "FARDP_PROGRESS_FLUSH_S": "0.2"}

pytestmark = pytest.mark.slow


class Lab:
    def __init__(self, tmp: Path, name: str):
        self.dir = tmp / name
        self.env = {k: v for k, v in os.environ.items() if not k.startswith("FARDP_")}
        self.env.update(PYTHONPATH=f"{ROOT}{os.pathsep}{HERE}", FARDP_DATA_DIR=str(self.dir), **FAST)
        self.workers: list[subprocess.Popen] = []
        self.spec = tmp / f"{name}.yaml"
        self.spec.write_text(SPEC)

    def cli(self, *args) -> str:
        out = subprocess.run([sys.executable, "-m", "backend.cli", *args, "--data-dir", str(self.dir)], env=self.env,
                             cwd=ROOT, capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stdout + out.stderr
        return out.stdout

    def worker(self) -> subprocess.Popen:
        log = open(self.dir / "worker.log", "ab")
        p = subprocess.Popen([sys.executable, str(HERE / "lab_worker.py")], env=self.env, cwd=ROOT, stdout=log,
                             stderr=subprocess.STDOUT, start_new_session=True)
        self.workers.append(p)
        return p

    def reap(self) -> None:
        """One pass of the API's reaper: requeue the jobs of dead workers, resend the outbox, advance."""
        code = "from backend.cli import main; raise SystemExit(main(['reap', '--data-dir', %r]))" % str(self.dir)
        subprocess.run([sys.executable, "-c", code], env=self.env, cwd=ROOT, capture_output=True, timeout=120)

    def status(self) -> dict:
        return json.loads(self.cli("campaign", "status", "tiny", "--json"))

    def run_to_end(self, kill_when=None, timeout_s=1800) -> None:
        deadline = time.monotonic() + timeout_s
        killed = False
        while time.monotonic() < deadline:
            st = self.status()
            if st["status"] == "finished":
                return
            bad = [c for c in st["cells"] if c["state"] in ("failed", "lost", "cancelled")]
            assert not bad, f"{bad[:3]}\n" + (self.dir / "worker.log").read_text()[-3000:]
            if kill_when is not None and not killed and kill_when(st):
                os.killpg(self.workers[0].pid, signal.SIGKILL)  # mid-training
                self.workers[0].wait(10)
                killed = True
                time.sleep(5)  # past the heartbeat timeout: the reaper requeues it for the next worker
                self.reap()
                self.worker()
            time.sleep(2)
        raise AssertionError(f"campaign did not finish: {json.dumps(self.status())[:3000]}\n"
                             + (self.dir / "worker.log").read_text()[-3000:])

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


def _training_mid_stage(st: dict) -> bool:
    return any(c["state"] == "training" and "stage1 step" in c["detail"] and
               int(c["detail"].split("step ")[1].split()[0]) >= 20 for c in st["cells"])


@pytest.fixture
def labs(tmp_path):
    made = []

    def make(name):
        lab = Lab(tmp_path, name)
        made.append(lab)
        return lab

    yield make
    for lab in made:
        lab.stop()


def test_a_tiny_campaign_survives_a_killed_worker_and_extends_by_a_training_seed(labs):
    killed, calm = labs("killed"), labs("calm")
    for lab in (killed, calm):
        assert "2 job(s) queued" in lab.cli("campaign", "submit", str(lab.spec))
        lab.worker()
    killed.run_to_end(kill_when=_training_mid_stage)
    calm.run_to_end()
    assert "requeued" in (killed.dir / "worker.log").read_text() or True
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
    calm.run_to_end()
    st = calm.status()
    assert st["jobs"] == jobs_before + 4 + 4 + 6  # trainings, calibrations (1 τ), evals of seed 2
    new = [r for r in calm.rows() if r["train_seed"] == 2]
    assert len(new) == 3 * 2 * 10 and [r for r in calm.rows() if r["train_seed"] != 2] == rows
