"""Stage 1 training throughput for the cpu-small preset, with images and with low-dim observations, and the
low-dim rate beside a busy neighbour.

Prints one JSON line: samples/s (median over timed windows of steps) and peak resident memory of each variant,
each measured in its own subprocess one after the other, with the project's thread policy (``fardp.threads``:
the config's threads, at most the usable cores, OpenMP threads waiting passively). ``lowdim_busy`` runs the
low-dim variant while a process this script starts spins on the last core; ``busy_neighbour_ratio`` is its
rate over the idle one's (1/2 is a fair share of 2 cores). ``--before`` also runs both low-dim variants
without the wait policy (libgomp's default spinning, as before ``fardp.threads``), the busy one with fewer steps
since it crawls; ``busy_neighbour_ratio_before`` is over the idle rate with the policy.

    python benchmarks/train_throughput.py [--steps 30] [--preset cpu-small] [--before]
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SPIN = "import os, sys\nos.sched_setaffinity(0, {int(sys.argv[1])})\nwhile True:\n    pass\n"


def measure(preset: str, obs: str, steps: int, data_dir: Path, policy: bool) -> dict:
    from fardp import threads

    if policy:
        threads.configure_process()  # what every fardp command does first, before torch loads
    import numpy as np

    from fardp.data.synthetic import write_two_mode_dataset
    from fardp.experiment import load_experiment
    from fardp.training.stage1 import Stage1Trainer

    data = data_dir / f"{obs}.zarr"
    write_two_mode_dataset(data, episodes=12, seconds=6.0, image_size=96 if obs == "images" else 0)
    over = [f"model.obs={obs}", f"stage1.steps={steps + 5}", "stage1.log_every=5", "stage1.ckpt_every=100000"]
    cfg = load_experiment(preset, over)
    tr = Stage1Trainer(cfg, data, data_dir / f"out-{obs}", show_progress=False)
    rates, used = [], []
    tr.train(on_metrics=lambda m: (rates.append(m["samples_per_s"]), used.append(m.get("threads"))))
    rates = rates[1:]  # the first window includes warm-up
    return {"samples_per_s": float(np.median(rates)), "steps_per_s": float(np.median(rates)) / cfg.stage1.optim.batch_size,
            "batch_size": cfg.stage1.optim.batch_size, "params": sum(p.numel() for p in tr.model.parameters()),
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, "threads": used[-1],
            "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY")}


def run_variant(args, obs: str, steps: int, busy: bool = False, policy: bool = True) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OMP_WAIT_POLICY")}
    cmd = [sys.executable, __file__, "--variant", obs, "--steps", str(steps), "--preset", args.preset]
    neighbour = None
    if busy:
        neighbour = subprocess.Popen([sys.executable, "-c", SPIN, str(max(os.sched_getaffinity(0)))])
    try:
        r = subprocess.run(cmd + ([] if policy else ["--no-policy"]), capture_output=True, text=True, check=True, env=env)
    finally:
        if neighbour is not None:
            neighbour.kill()
            neighbour.wait()
    return json.loads(r.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--preset", default="cpu-small")
    ap.add_argument("--before", action="store_true", help="also the busy variant without the wait policy")
    ap.add_argument("--variant", choices=["images", "lowdim"], help=argparse.SUPPRESS)  # internal: one subprocess
    ap.add_argument("--no-policy", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.variant:
        with tempfile.TemporaryDirectory() as d:
            print(json.dumps(measure(args.preset, args.variant, args.steps, Path(d), not args.no_policy)))
        return
    out = {"preset": args.preset, "benchmark": "stage1_train_throughput", "load_1min": os.getloadavg()[0]}
    t0 = time.time()
    out["lowdim"] = run_variant(args, "lowdim", args.steps)
    out["lowdim_busy"] = run_variant(args, "lowdim", args.steps, busy=True)
    out["busy_neighbour_ratio"] = round(out["lowdim_busy"]["samples_per_s"] / out["lowdim"]["samples_per_s"], 3)
    out["images"] = run_variant(args, "images", args.steps)
    if args.before:
        out["lowdim_before"] = run_variant(args, "lowdim", args.steps, policy=False)
        out["lowdim_busy_before"] = run_variant(args, "lowdim", max(10, args.steps // 3), busy=True, policy=False)
        out["busy_neighbour_ratio_before"] = round(out["lowdim_busy_before"]["samples_per_s"]
                                                   / out["lowdim"]["samples_per_s"], 3)
    out["wall_s"] = round(time.time() - t0, 1)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
