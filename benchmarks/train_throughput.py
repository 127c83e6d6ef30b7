"""Stage 1 training throughput for the cpu-small preset, with images and with low-dim observations.

Prints one JSON line: samples/s (median over timed windows of steps) and peak resident memory of
each variant, measured in its own subprocess one after the other on this machine.

    python benchmarks/train_throughput.py [--steps 30] [--preset cpu-small]
"""
from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def measure(preset: str, obs: str, steps: int, data_dir: Path) -> dict:
    import numpy as np

    from fardp.data.synthetic import write_two_mode_dataset
    from fardp.experiment import load_experiment
    from fardp.training.stage1 import Stage1Trainer

    data = data_dir / f"{obs}.zarr"
    write_two_mode_dataset(data, episodes=12, seconds=6.0, image_size=96 if obs == "images" else 0)
    over = [f"model.obs={obs}", f"stage1.steps={steps + 5}", "stage1.log_every=5", "stage1.ckpt_every=100000"]
    cfg = load_experiment(preset, over)
    tr = Stage1Trainer(cfg, data, data_dir / f"out-{obs}", show_progress=False)
    rates = []
    tr.train(on_metrics=lambda m: rates.append(m["samples_per_s"]))
    rates = rates[1:]  # the first window includes warm-up
    return {"samples_per_s": float(np.median(rates)), "steps_per_s": float(np.median(rates)) / cfg.stage1.optim.batch_size,
            "batch_size": cfg.stage1.optim.batch_size, "params": sum(p.numel() for p in tr.model.parameters()),
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--preset", default="cpu-small")
    ap.add_argument("--variant", choices=["images", "lowdim"], help=argparse.SUPPRESS)  # internal: one subprocess
    args = ap.parse_args()
    if args.variant:
        with tempfile.TemporaryDirectory() as d:
            print(json.dumps(measure(args.preset, args.variant, args.steps, Path(d))))
        return
    out = {"preset": args.preset, "benchmark": "stage1_train_throughput"}
    t0 = time.time()
    for v in ("lowdim", "images"):
        r = subprocess.run([sys.executable, __file__, "--variant", v, "--steps", str(args.steps), "--preset", args.preset],
                           capture_output=True, text=True, check=True)
        out[v] = json.loads(r.stdout.strip().splitlines()[-1])
    out["wall_s"] = round(time.time() - t0, 1)
    import torch

    out["torch_threads"] = torch.get_num_threads()
    print(json.dumps(out))


if __name__ == "__main__":
    main()
