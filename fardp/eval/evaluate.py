"""Closed-loop evaluation: trials through the latency-faithful harness, saved as TrialRecords, summarised
as k/n with a Wilson 95% interval, the pre-contact lane distribution and the failure categories."""
from __future__ import annotations

import dataclasses
import time
from collections import Counter
from pathlib import Path
from typing import Callable

import numpy as np
from tqdm.auto import tqdm

from fardp.records import LANES, TrialRecord
from fardp.eval.latency import check_profile_fits
from fardp.eval.stats import wilson


def sim_config_for(sim_cfg, obs: str):
    """The simulator renders cameras only when the policy reads images."""
    return dataclasses.replace(sim_cfg, cameras=(obs == "images"), lowdim=True)


def evaluate(make_policy: Callable[[], object], task: str, seeds: list[int], sim_cfg, latency=None,
             method: str = "fardp", config: dict | None = None, out_dir: str | Path | None = None,
             on_trial: Callable[[Path], None] = lambda p: None, check_cancel: Callable[[], None] = lambda: None,
             progress: bool = True, profile_method: str | None = None, latency_profile: str | Path | None = None,
             physics_shift: float = 0.0) -> list[TrialRecord]:
    """Trials of one policy on ``seeds``. ``latency``: None or "measured" (wall clock), "profile" (drawn from
    the latency profile of ``profile_method``, default ``method``), seconds, or a callable (obs, step) -> s.
    ``physics_shift``: the hidden parameters drawn beyond their training range (fardp.sim.physics_shift; 0: in
    it), recorded in every trial's info."""
    from fardp.sim.physics_shift import check_physics_shift
    from fardp.eval.latency import latency_model
    from fardp.sim.rollout import rollout
    from fardp.sim.env import make_env

    lat_model = latency_model(latency, profile_method or method, latency_profile)  # fails before any trial runs
    options = {"physics_shift": check_physics_shift(physics_shift)}  # so does a bad shift
    env = make_env(task, sim_cfg)
    policy = make_policy()
    records = []
    try:
        for seed in tqdm(seeds, desc=f"eval {method} on {task}", disable=not progress, leave=False):
            check_cancel()
            rec = rollout(policy, env, latency=lat_model, seed=seed, options=options, method=method, config=config)
            records.append(rec)
            if out_dir is not None:
                on_trial(rec.save(out_dir, name=f"trial_{method}_{task}_{seed:06d}"))
    finally:
        env.close()
    return records


def summarize(records: list[TrialRecord]) -> dict:
    n = len(records)
    k = sum(r.outcome == "success" for r in records)
    lo, hi = wilson(k, n)
    lanes = Counter(r.lane for r in records if r.lane)
    lat = _pooled(records, "latency_s")
    wall = _pooled(records, "measured_latency_s")
    out = {"n": n, "k": k, "success_rate": k / n if n else 0.0, "wilson95": [lo, hi],
           "lanes": {lane: lanes.get(lane, 0) for lane in LANES},
           "failures": dict(Counter(r.failure_category for r in records if r.outcome != "success")),
           "latency_median_ms": float(np.median(lat) * 1e3) if len(lat) else None,  # as charged
           "latency_measured_median_ms": float(np.median(wall) * 1e3) if len(wall) else None}
    return out


def _pooled(records: list[TrialRecord], channel: str) -> np.ndarray:
    return np.concatenate([r.traces[channel].values for r in records if channel in r.traces] or [np.zeros(0)])


def format_summary(s: dict, title: str = "") -> str:
    lo, hi = s["wilson95"]
    lanes = "  ".join(f"{k}:{v}" for k, v in s["lanes"].items())
    lines = [f"{title}success {s['k']}/{s['n']} = {100 * s['success_rate']:.0f}%  (Wilson 95% {100 * lo:.0f}-{100 * hi:.0f}%)",
             f"  pre-contact lanes  {lanes}"]
    if s["failures"]:
        lines.append("  failures  " + "  ".join(f"{k}:{v}" for k, v in s["failures"].items()))
    if s["latency_median_ms"] is not None:
        lines.append(f"  median control-step latency {s['latency_median_ms']:.1f} ms")
    return "\n".join(lines)


def float16_folder(method: str, workdir: Path) -> Path:
    """``RUN/float16``: the run's policy files exported as ``fardp export weights`` writes them (made once; the
    rounding is deterministic, so a retry that finds the folder acts with the same weights)."""
    from fardp.eval.config import FLOAT16_FOLDER
    from fardp.policies.weights_export import export_weights
    from fardp.rundir import MANIFEST_FILE

    out = Path(workdir) / FLOAT16_FOLDER
    if not (out / MANIFEST_FILE).exists():  # the manifest is written last: a folder without it is half made
        if out.exists():
            import shutil

            shutil.rmtree(out)
        export_weights(workdir, out, method=method)
    return out


def run_stage(spec, workdir: Path, hooks, cfg) -> dict:
    """Pipeline entry: evaluate the run in ``workdir`` on the spec's task; trials go to ``workdir/eval/trials``.
    ``cfg``: the run's resolved config."""
    from fardp.config import to_dict
    from fardp.policies.registry import build_policy
    from fardp.policies.runtime_config import settle_runtime, with_runtime

    workdir = Path(workdir)
    seeds = [cfg.eval.seed_start + i for i in range(cfg.eval.trials)]
    t0 = time.perf_counter()
    done = []

    def trial(p: Path):
        done.append(p)
        hooks.on_trial(p)
        hooks.on_progress(len(done) / len(seeds), f"eval trial {len(done)}/{len(seeds)}")

    policy_dir = float16_folder(spec.method, workdir) if cfg.eval.weights == "float16" else workdir
    # the runtime section, then the run's calibration / Stage 2; a policy with a threads option acts on one
    # intra-op thread unless the config says otherwise, as `fardp eval` does: batch-1 inference gains nothing from
    # more, and a cell then gives the same trials on any machine (more threads sum in another order)
    from fardp.policies.registry import runtime_options

    one = {"threads": 1} if "threads" in runtime_options(spec.method) and cfg.runtime.threads is None else None
    settled = settle_runtime(spec.method, policy_dir, cfg, one)
    check_profile_fits(cfg.eval.latency_spec(), settled.options())  # a changed call count would be charged as configured
    records = evaluate(lambda: build_policy(spec.method, policy_dir, cfg, seed=spec.seed, **settled.options()), spec.task,
                       seeds, sim_config_for(cfg.sim, cfg.model.obs), cfg.eval.latency_spec(), method=spec.method,
                       config=to_dict(with_runtime(cfg, settled)), out_dir=workdir / "eval" / "trials", on_trial=trial,
                       check_cancel=hooks.check_cancel, progress=False, latency_profile=cfg.eval.latency_profile or None,
                       physics_shift=cfg.eval.physics_shift)
    # the threshold FA-RDP ran with (runtime.tau, RUN/calibration.json or Stage 2's), as each trial records it: a later
    # calibration can tell whether this evaluation still holds
    tau = records[0].info.get("tau") if records else None
    # the share of control steps in the high-frequency mode, as `fardp calibrate` measures it (its tie-break)
    h_share = [float(np.mean(r.traces["mode"].values)) for r in records if "mode" in r.traces]
    return {**summarize(records), "wall_s": time.perf_counter() - t0, "tau": tau,
            "h_share": float(np.mean(h_share)) if h_share else 0.0}
