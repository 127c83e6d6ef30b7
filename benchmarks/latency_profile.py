"""Measure each method's per-call latency distribution once, on a quiet machine, and write the latency profile
that protocol v2 charges in sim (``eval.latency=profile``, fardp/eval/latency.py).

    python benchmarks/latency_profile.py                      # all registered methods, cpu-small, one thread
    python benchmarks/latency_profile.py --methods fardp implicit_rdp --out /tmp/profile.json

Latency depends on the network and the sampler, not on the weights, so each method is trained for one step per
stage (through the registry and the pipeline, on a few demos) and its policy is then driven by a synthetic
observation stream at the nominal rate for ``--seconds`` of sim time per mode, one torch thread, after a warm-up.
Each call is classified as a slow tick or a control step of its mode (``tick_l``, ``step_l``, ``tick_h``,
``step_h``); FA-RDP is run pinned to each mode in turn, so its profile holds all four kinds.

Run it with nothing else on the machine (pause long jobs with ``kill -STOP``): that is the point of a profile.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from fardp.provenance import code_commit  # noqa: E402
from fardp.vocabulary.tasks import SWITCH_TOGGLE  # noqa: E402

TASK = SWITCH_TOGGLE
ONE_STEP = ["stage1.steps=1", "stage2.optim.steps=1", "stage3.optim.steps=1", "stage1.warmup_steps=0",
            "stage3.optim.warmup_steps=0", "demos.episodes=4", "demos.workers=1", "stage1.threads=1",
            "stage2.optim.threads=1", "stage3.optim.threads=1", "stage1.ckpt_every=1000000",
            "stage3.optim.ckpt_every=1000000"]
BASE = "fardp"  # the run whose demos every method shares (and that the registry's evaluates_run_of / stage1_of name)
MODES = ["l", "h"]  # a runtime that switches modes (a method with the mode_policy option) is profiled in each


def modes_of(method: str) -> list:
    from fardp.policies.registry import runtime_options

    return MODES if "mode_policy" in runtime_options(method) else [None]


def machine() -> str:
    try:
        cpu = next(line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name"))
    except (OSError, StopIteration):
        cpu = platform.processor() or "unknown CPU"
    import torch

    return f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, torch {torch.__version__}, 1 thread"


def train_tiny_runs(methods: list[str], work: Path, preset: str) -> dict[str, Path]:
    """One-step runs of every method (through the registry's stages), sharing one demo set and FA-RDP's run."""
    from fardp.pipeline import JobSpec, StageHooks, run_pipeline
    from fardp.policies.registry import get_spec

    runs = {}
    fardp_run = work / BASE
    run_pipeline(JobSpec(task=TASK, method=BASE, preset=preset, overrides=ONE_STEP,
                         stages=["demos", "stage1", "stage2", "stage3"]), fardp_run, StageHooks())
    for m in methods:
        if m == BASE or get_spec(m).evaluates_run_of == BASE:
            runs[m] = fardp_run  # hf_alone / hf_distilled are FA-RDP's checkpoints run another way
            continue
        stages = [s for s in ("stage1", "stage2", "stage3") if s in get_spec(m).stages]
        run = work / m
        (run / "demos").mkdir(parents=True, exist_ok=True)
        if not (run / "demos" / "demos.zarr").exists():
            (run / "demos" / "demos.zarr").symlink_to((fardp_run / "demos" / "demos.zarr").resolve())
        if get_spec(m).stage1_of == BASE and not (run / "stage1").exists():
            (run / "stage1").symlink_to((fardp_run / "stage1").resolve())
        run_pipeline(JobSpec(task=TASK, method=m, preset=preset, overrides=ONE_STEP, stages=stages), run, StageHooks())
        runs[m] = run
    return runs


def measure(policy, seconds: float, lowdim_dim: int, warmup_s: float = 2.0) -> dict[str, list[float]]:
    """Wall seconds of each act() by call kind, driving the policy at its nominal rate for ``seconds``."""
    from fardp.data.synthetic import SyntheticObsStream
    from fardp.eval.latency import call_kind

    stream, t, out = SyntheticObsStream(0, lowdim_dim=lowdim_dim), 1.0, {}
    policy.reset(seed=0)
    while t < 1.0 + warmup_s + seconds:
        t0 = time.perf_counter()
        step = policy.act(stream.obs(t))
        wall = time.perf_counter() - t0
        if t >= 1.0 + warmup_s:  # the first chunks pay for allocation and lazy initialisation
            out.setdefault(call_kind(step.info), []).append(wall)
        t += step.hold
    return out


def summarise(samples: list[float]) -> dict:
    from fardp.eval.latency import QUANTILES

    ms = np.asarray(samples) * 1e3
    return {"n": int(len(ms)), "median_ms": round(float(np.median(ms)), 4), "mean_ms": round(float(ms.mean()), 4),
            "quantiles_ms": [round(float(q), 4) for q in np.quantile(ms, QUANTILES)]}


def main(argv=None) -> int:
    from fardp.policies.registry import method_names

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--preset", default="cpu-small", help="network sizes to profile [cpu-small]")
    p.add_argument("--methods", nargs="+", default=None, help=f"methods [all: {', '.join(method_names())}]")
    p.add_argument("--seconds", type=float, default=20.0, help="sim seconds of calls per method and mode [20]")
    p.add_argument("--work", default="runs/latency_profile", help="folder for the one-step runs")
    p.add_argument("--out", default="benchmarks/results/latency_profile.json", help="profile file to write")
    args = p.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    import torch

    torch.set_num_threads(1)
    from fardp.experiment import load_experiment
    from fardp.policies.registry import build_policy

    methods = args.methods or method_names()
    runs = train_tiny_runs(methods, Path(args.work), args.preset)
    profile = {"machine": machine(), "commit": code_commit(), "measured": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
               "preset": args.preset, "seconds_per_mode": args.seconds, "threads": 1, "methods": {}}
    for m in methods:
        lowdim_dim = _lowdim_dim(runs[m])
        samples: dict[str, list[float]] = {}
        for mode in modes_of(m):
            extra = [f"eval.mode_policy={mode}"] if mode else []
            cfg = load_experiment(args.preset, ONE_STEP + extra)
            for kind, vals in measure(build_policy(m, runs[m], cfg), args.seconds, lowdim_dim).items():
                samples.setdefault(kind, []).extend(vals)
        profile["methods"][m] = {k: summarise(v) for k, v in sorted(samples.items())}
        print(json.dumps({"method": m, **{k: v["median_ms"] for k, v in profile["methods"][m].items()}}), flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(profile, indent=1) + "\n")
    print(f"wrote {out}")
    return 0


def _lowdim_dim(run: Path) -> int:
    """The low-dim observation width the run was trained on (its normaliser's)."""
    import glob

    from fardp import rundir

    ck = rundir.load(sorted(glob.glob(str(run / "stage1" / "*.pt")))[0])
    return int(len(ck["normalizer"]["lowdim"]["shift"]))


if __name__ == "__main__":
    sys.exit(main())
