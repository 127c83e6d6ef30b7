"""A stand-in training stage for the job-machinery tests (crash, cancel, progress) that do not
need the real stages: it "trains" for N steps, writes checkpoints atomically, resumes from the
newest one, reports progress/metrics/logs and saves a trial record every few steps.

Registered in ``fardp.pipeline.STAGES`` by the tests and by ``lab_worker.py`` (a stage takes the run's resolved
config as its fourth argument; these ignore it); parameters come
from the environment because a JobSpec carries only validated config overrides."""
from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

from fardp.records import Trace, TrialRecord

STAGE = "train_test"
REF = "lab_stages:run_train"


def run_train(spec, workdir: Path, hooks, cfg=None) -> dict:
    steps = int(os.environ.get("LAB_TEST_STEPS", "20"))
    sleep = float(os.environ.get("LAB_TEST_SLEEP", "0.02"))
    every = int(os.environ.get("LAB_TEST_CKPT_EVERY", "5"))
    fail_at = int(os.environ.get("LAB_TEST_FAIL_AT", "-1"))
    out = Path(workdir) / STAGE
    out.mkdir(parents=True, exist_ok=True)
    start, parent = 0, None
    done = sorted(out.glob("ckpt_*.json"), key=lambda p: int(p.stem.split("_")[1]))
    if done:  # resume from the newest complete checkpoint
        parent = done[-1]
        start = json.loads(parent.read_text())["step"]
        hooks.on_log(f"resumed from step {start}")
        # A crash can fall between writing a file and reporting it: re-report what the resume relies
        # on. Registration is idempotent (checkpoints by sha256, trials by uid).
        hooks.on_checkpoint(parent, {"step": start, "parent": str(done[-2]) if len(done) > 1 else None})
        for trial in sorted((out / "trials").glob("*.json")):
            hooks.on_trial(trial)
    for step in range(start + 1, steps + 1):
        hooks.check_cancel()
        time.sleep(sleep)
        hooks.on_progress(step / steps, f"step {step}/{steps}")
        hooks.on_metrics({"step": step, "loss": 1.0 / step})
        if step % every == 0:
            # the trial first, then the checkpoint: resuming from step k implies trial k was saved
            rec = TrialRecord(task=spec.task, method=spec.method, outcome="success", seed=step, lane="left",
                              uid=f"trainstep{step:06d}" + (f"-job{Path(workdir).parent.name}"
                                                            if os.environ.get("LAB_TEST_UID_PER_JOB") else ""),
                              traces={"force_z": Trace(np.arange(30) / 30.0, np.sin(np.arange(30.0)))})
            hooks.on_trial(rec.save(out / "trials"))
            path = out / f"ckpt_{step}.json"
            tmp = out / f".ckpt_{step}.json.tmp"
            tmp.write_text(json.dumps({"step": step, "weights": [step] * 1000}))
            tmp.replace(path)  # atomic: the file appears complete or not at all
            hooks.on_checkpoint(path, {"step": step, "parent": str(parent) if parent else None})
            parent = path
        if step == fail_at:
            raise RuntimeError(f"boom at step {step}")
    return {"steps": steps}


DIVERGE_STAGE = "diverge_test"
DIVERGE_REF = "lab_stages:run_diverge"


def run_diverge(spec, workdir: Path, hooks, cfg=None) -> dict:
    """The real training loop (``fardp.training.loop.run_loop``) on a toy regression with a learning rate
    that diverges (``LAB_TEST_LR``, default 1e30). It first reports a NaN metric, as a diverging stage's
    logger would."""
    import torch

    from fardp.training.config import OptimConfig
    from fardp.training.loop import make_state, run_loop

    torch.manual_seed(0)
    model = torch.nn.Linear(4, 1)
    cfg = OptimConfig(steps=50, batch_size=8, lr=float(os.environ.get("LAB_TEST_LR", "1e30")), warmup_steps=0,
                      log_every=1, ckpt_every=1000, threads=1)
    state = make_state(model, cfg, params=[{"params": list(model.parameters())}])
    hooks.on_metrics({"step": 0, "loss": float("nan"), "grad_norm": float("inf")})

    def loss_fn(st):
        x = torch.randn(8, 4, generator=st.torch_gen)
        loss = ((st.model(x) - 1.0) ** 2).mean()
        return loss, {"loss": float(loss)}

    last = run_loop(state, cfg, loss_fn, lambda st: None, hooks.on_metrics, hooks.check_cancel, show_progress=False)
    return {"loss": last.get("loss")}


LOOP_STAGE = "loop_test"
LOOP_REF = "lab_stages:run_loop_stage"


def run_loop_stage(spec, workdir: Path, hooks, cfg=None) -> dict:
    """The real training loop with its checkpoint and resume (``run_loop``, ``rundir.save_atomic``) on a toy
    regression: ``LAB_TEST_STEPS`` steps of ``LAB_TEST_SLEEP`` s each, a periodic checkpoint every
    ``LAB_TEST_CKPT_EVERY`` steps. Its result says at which step it started (0, or the checkpoint it resumed)."""
    import torch

    from fardp import rundir
    from fardp.training.config import OptimConfig
    from fardp.training.loop import make_state, run_loop

    sleep = float(os.environ.get("LAB_TEST_SLEEP", "0.02"))
    cfg = OptimConfig(steps=int(os.environ.get("LAB_TEST_STEPS", "200")), batch_size=8, lr=1e-2, warmup_steps=0,
                      log_every=1, ckpt_every=int(os.environ.get("LAB_TEST_CKPT_EVERY", "100")), threads=1)
    torch.manual_seed(0)
    model = torch.nn.Linear(4, 1)
    state = make_state(model, cfg, params=[{"params": list(model.parameters())}])
    path = Path(workdir) / LOOP_STAGE / "loop.pt"
    if path.exists():
        state.load_state_dict(rundir.load(path)["state"])
        hooks.on_log(f"resumed from step {state.step}")
    started_at = state.step

    def loss_fn(st):
        time.sleep(sleep)
        x = torch.randn(8, 4, generator=st.torch_gen)
        loss = ((st.model(x) - 1.0) ** 2).mean()
        return loss, {"loss": float(loss)}

    def save(st):
        hooks.on_checkpoint(rundir.save_atomic({"state": st.state_dict()}, path), {"step": st.step})

    run_loop(state, cfg, loss_fn, save, hooks.on_metrics, hooks.check_cancel, show_progress=False)
    return {"started_at": started_at, "steps": state.step}


THREADS_STAGE = "threads_test"
THREADS_REF = "lab_stages:run_threads_stage"


def run_threads_stage(spec, workdir: Path, hooks, cfg=None) -> dict:
    """A few steps of the real training loop asking for ``LAB_TEST_THREADS`` threads; reports what torch ran
    with and the OpenMP environment the pool process had."""
    import torch

    from fardp.training.config import OptimConfig
    from fardp.training.loop import make_state, run_loop

    cfg = OptimConfig(steps=3, batch_size=8, lr=1e-2, warmup_steps=0, log_every=1, ckpt_every=1000,
                      threads=int(os.environ.get("LAB_TEST_THREADS", "2")))
    model = torch.nn.Linear(4, 1)
    state = make_state(model, cfg, params=[{"params": list(model.parameters())}])

    def loss_fn(st):
        loss = ((st.model(torch.randn(8, 4, generator=st.torch_gen)) - 1.0) ** 2).mean()
        return loss, {"loss": float(loss)}

    run_loop(state, cfg, loss_fn, lambda st: None, hooks.on_metrics, hooks.check_cancel, show_progress=False)
    return {"num_threads": torch.get_num_threads(), "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY"),
            "omp_num_threads": os.environ.get("OMP_NUM_THREADS")}


DEMOS_REF = "lab_stages:run_demos"


def run_demos(spec, workdir: Path, hooks, cfg=None) -> dict:
    """A stand-in demos stage: a small "dataset" where the real one goes (``workdir/demos/demos.zarr``),
    whose content depends on the job's seed, so that the lineage tests can check its hash."""
    final = Path(workdir) / "demos" / "demos.zarr"
    (final / "episode_0").mkdir(parents=True, exist_ok=True)
    (final / "episode_0" / "actions.bin").write_bytes(bytes(range(256)) * 4 + str(spec.seed).encode())
    (final / ".zattrs").write_text(json.dumps({"task": spec.task, "episodes": 1}))
    hooks.on_log("demos: 1 stand-in episode")
    return {"episodes": 1, "task": spec.task, "path": str(final)}


def run_lineage_job(lab, monkeypatch, seed: int = 3, ckpt_every: int = 5) -> int:
    """demos (stand-in) → train_test (stand-in: 10 steps, a checkpoint and a trial every ``ckpt_every``), run by
    the worker's runner. The stand-in's trial uids are fixed: a second job in one test saves none."""
    from backend.worker.runner import run_job_attempt
    from fardp import pipeline

    monkeypatch.setitem(pipeline.STAGES, "demos", DEMOS_REF)
    monkeypatch.setitem(pipeline.STAGES, STAGE, REF)
    monkeypatch.setenv("LAB_TEST_STEPS", "10")
    monkeypatch.setenv("LAB_TEST_SLEEP", "0")
    monkeypatch.setenv("LAB_TEST_CKPT_EVERY", str(ckpt_every))
    r = lab.post("/jobs", {"task": "dual_button_press", "stages": ["demos", STAGE], "seed": seed})
    assert r.status_code == 201, r.text
    job_id = r.json()["id"]
    assert run_job_attempt(lab.settings, job_id, 1) == "succeeded"
    return job_id
