"""Scripted demonstration collection: run the demonstrator in worker processes, keep the successful
episodes, and write them to an episode dataset (also the ``demos`` stage of the pipeline).

Each episode has its own seed (``base_seed * 1_000_003 + index``), so a dataset is reproducible whatever
the number of workers. Demos that share a layout (``lanes_per_layout`` > 1) still draw their own hidden physics
(button stiffness, switch torque, box mass and friction) from a seed of their own, ``params_seed``: the contact
phase then learns from as many springs, detents and boxes as there are demos. Workers simulate and send finished episodes back; only the parent process writes
the dataset (one zarr writer).
"""
from __future__ import annotations

import multiprocessing as mp
import os
import time
from dataclasses import asdict, replace
from pathlib import Path

from fardp.data.episodes import EpisodeDatasetWriter
from fardp.recorder import MultiRateRecorder
from fardp.sim.config import DemosConfig, SimConfig, check_lanes_per_layout
from fardp.sim.tasks import get_task

SEED_STRIDE = 1_000_003
PARAMS_STREAM = 500_000  # params seeds of shared-layout demos: episode_seed(base, PARAMS_STREAM + attempt)


def episode_seed(base_seed: int, index: int) -> int:
    return (base_seed * SEED_STRIDE + index) % (2**31)


_worker_env = None


def _init_worker(task: str, cfg: SimConfig) -> None:
    global _worker_env
    from fardp.sim.env import make_env

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    _worker_env = make_env(task, cfg)


def run_demo_episode(env, seed: int, lane: str | None = None, params_seed: int | None = None) -> tuple[dict, dict]:
    """One scripted episode on ``env``: (streams for the writer, episode attrs). ``seed`` draws the layout (and
    the sensor noise); ``params_seed`` the hidden physics (default: ``seed`` too)."""
    from fardp.sim.rollout import rollout
    from fardp.sim.demonstrator import ScriptedDemonstrator

    rec = MultiRateRecorder()
    demo = ScriptedDemonstrator(env, lane=lane, seed=seed)
    params_seed = seed if params_seed is None else int(params_seed)
    trial = rollout(demo, env, latency=0.0, seed=seed, recorder=rec, method="scripted",
                    options={"params_seed": params_seed})
    attrs = {
        "seed": seed, "params_seed": params_seed, "lane": trial.lane, "scripted_lane": demo.lane, "success": trial.outcome == "success",
        "failure_category": trial.failure_category, "params": trial.info["params"], "layout": trial.info["layout"],
        "duration_s": trial.duration_s, "source": "sim", "task": env.task.name,
        # when the task was done: demos run on through their retract, training may stop at this time
        "success_t": env.outcome.decided_t if trial.outcome == "success" else None,
    }
    return rec.streams(), attrs


def _work(args: tuple[int, str | None, int]):
    seed, lane, params_seed = args
    return run_demo_episode(_worker_env, seed, lane, params_seed)


def demo_jobs(seed: int, attempts: int, lane: str | None = None, lanes_per_layout: int = 1
              ) -> list[tuple[int, str | None, int]]:
    """(episode seed, lane or None, params seed) per attempt. With ``lanes_per_layout`` k > 1, k consecutive
    attempts share one layout seed and take k different lanes (a random choice per layout), so whole layouts
    stay together in the episode-ordered train/calibration split; each attempt draws its own hidden physics."""
    check_lanes_per_layout(lanes_per_layout, lane)
    if lanes_per_layout == 1:  # a demo's one seed draws its layout and its physics, as always
        return [(episode_seed(seed, i), lane, episode_seed(seed, i)) for i in range(attempts)]
    import numpy as np

    from fardp.records import LANES

    jobs = []
    for layout in range((attempts + lanes_per_layout - 1) // lanes_per_layout):
        s = episode_seed(seed, layout)
        lanes = np.random.default_rng(s).permutation(LANES)[:lanes_per_layout]
        jobs += [(s, str(name)) for name in lanes]
    return [(s, name, episode_seed(seed, PARAMS_STREAM + j)) for j, (s, name) in enumerate(jobs[:attempts])]


def collect_demos(task: str, out: str | Path, episodes: int, *, workers: int = 1, seed: int = 0,
                  sim: SimConfig | None = None, lane: str | None = None, progress: bool = True,
                  on_progress=None, should_cancel=None, max_attempts_factor: float = 2.0,
                  lanes_per_layout: int = 1) -> dict:
    """Collect ``episodes`` successful scripted demos of ``task`` into the dataset at ``out``."""
    task_name = get_task(task).name  # validates the name (lists known tasks)
    # demos run to the demonstrator's end (its retract is part of the demonstration)
    sim = replace(sim or SimConfig(), end_on_success=False)
    max_attempts = max(episodes, int(episodes * max_attempts_factor))
    jobs = demo_jobs(seed, max_attempts, lane, lanes_per_layout)  # bad lane options fail before anything is written
    writer = EpisodeDatasetWriter(out, task=task_name, source="sim", sim=asdict(sim))
    kept, failed, t0 = 0, 0, time.perf_counter()
    bar = _progress_bar(episodes, task_name) if progress else None
    workers = pool_size(workers)
    if workers <= 1:
        _init_worker(task_name, sim)
        results = map(_work, jobs)
        pool = None
    else:
        pool = mp.get_context("spawn").Pool(workers, initializer=_init_worker, initargs=(task_name, sim))
        results = pool.imap(_work, jobs, chunksize=1)  # ordered: the dataset does not depend on scheduling
    try:
        for streams, attrs in results:
            if attrs["success"]:
                writer.write_episode(streams, attrs=attrs)
                kept += 1
                if bar is not None:
                    bar.update(1)
                if on_progress is not None:
                    on_progress(kept / episodes, f"{kept}/{episodes} demos")
            else:
                failed += 1
            if kept >= episodes or (should_cancel is not None and should_cancel()):
                break
    finally:
        if pool is not None:
            pool.terminate()
            pool.join()
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t0
    return {"task": task_name, "path": str(out), "episodes": kept, "failed_attempts": failed,
            "wall_s": round(wall, 3), "episodes_per_s": round(kept / wall, 3) if wall > 0 else None,
            "workers": workers}


def pool_size(requested: int) -> int:
    """The simulator processes a collection may start: at most ``requested`` and this process's cores, and none
    (1: in this process) inside a daemonic process such as a Celery prefork worker's child, which multiprocessing
    forbids to have children. The dataset is the same for any size (results come back in order)."""
    from fardp.threads import usable_cores

    if mp.current_process().daemon:
        return 1
    return max(1, min(int(requested), usable_cores()))


def _progress_bar(total: int, task: str):
    from tqdm import tqdm

    return tqdm(total=total, desc=f"demos {task}", unit="ep")


def run_stage(spec, workdir, hooks, cfg) -> dict:
    """Pipeline stage ``demos``: writes ``workdir/demos/demos.zarr``. ``cfg``: the run's resolved config."""
    from fardp.interfaces import Cancelled

    demos: DemosConfig = cfg.demos
    out_dir = Path(workdir) / "demos"
    out_dir.mkdir(parents=True, exist_ok=True)
    final = out_dir / "demos.zarr"
    tmp = out_dir / "demos.zarr.partial"
    if tmp.exists():  # an interrupted run: start the dataset again (episodes are cheap to redo)
        import shutil
        shutil.rmtree(tmp)
    cancelled = {"flag": False}

    def should_cancel():
        cancelled["flag"] = bool(hooks.should_cancel())
        return cancelled["flag"]

    result = collect_demos(spec.task, tmp, demos.episodes, workers=demos.workers, seed=demos.seed + spec.seed,
                           sim=cfg.sim, progress=False, on_progress=hooks.on_progress, should_cancel=should_cancel,
                           max_attempts_factor=demos.max_attempts_factor, lanes_per_layout=demos.lanes_per_layout)
    if cancelled["flag"]:
        raise Cancelled()
    if result["episodes"] < demos.episodes:
        raise RuntimeError(f"demos: only {result['episodes']} of {demos.episodes} scripted episodes succeeded")
    if final.exists():
        import shutil
        shutil.rmtree(final)
    tmp.rename(final)  # the dataset appears whole or not at all
    result["path"] = str(final)
    hooks.on_log(f"demos: {result['episodes']} episodes of {result['task']} in {result['wall_s']} s")
    return result
