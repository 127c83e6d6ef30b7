"""Does Stage 1 sample the demonstrated modes? Draws N mode-l samples (DDIM, eta = 0) of the first chunk of
each layout's first training window and prints a histogram of one action coordinate at the chunk's last step,
next to the demonstrated values of that layout (all of them with ``demos.lanes_per_layout`` > 1; layouts are
grouped by their identical first low-dim observation). A model that has the lanes as modes puts its samples
near the demonstrated values and hits each of them; a blob around 0 means it has not learned them.

It also redraws the same samples with a fresh realisation of the simulated sensor's white noise on the
wrench (``sim.wrench_noise_std``, 0.2 N and 0.02 N m by default) and reports the median change: in free
motion the wrench is only noise, so a chunk that moves with it is keyed on the noise of its demos. Each of
those samples has its own noise draw, so their near/hit figures say whether the lanes come back as modes once
the wrench differs per sample: all samples of one window share its recorded noise, and a network that picks
the lane from that noise sends them all one way.

    python benchmarks/studies/first_chunk_modes.py --ckpt runs/x/stage1/stage1.pt --data runs/x/demos/demos.zarr
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

NEAR_MM = 20.0  # a sample this close to a demonstrated value counts as on that demo's lane
HIT_SHARE = 1 / 16  # a demonstrated value is hit if at least this share of the samples is near it


def layout_groups(windows) -> list[list[int]]:
    """First windows of the episodes, grouped by layout (one group per episode without low-dim input)."""
    from fardp.data.windows import LOWDIM

    groups: dict = {}
    for i, e in enumerate(windows.episode_start):
        key = tuple(np.round(windows.arrays[LOWDIM][e].ravel(), 5)) if LOWDIM in windows.arrays else i
        groups.setdefault(key, []).append(int(e))
    return list(groups.values())


def sample_last_step(model, nz, batch, a_K, steps: int, dim: int) -> np.ndarray:
    """mm of action coordinate ``dim`` at the chunk's last step, one per sample."""
    from fardp.data.windows import WRENCH_L

    with torch.no_grad():
        ctx = model.encode_slow(batch)
        x = model.sample(model.encode_force(ctx, batch[WRENCH_L], "l"), a_K, "l", steps)
    return 1000 * nz.unnormalize("action", x).numpy()[:, -1, dim]


def near_and_hit(samples_mm: np.ndarray, demos_mm: list[float]) -> tuple[float, int]:
    """Share of the samples within NEAR_MM of a demonstrated value, and how many demonstrated values get at
    least HIT_SHARE of the samples."""
    dist = np.abs(samples_mm[:, None] - np.array(demos_mm)[None])  # (samples, demos)
    near = dist.min(1) < NEAR_MM
    per_demo = np.bincount(dist.argmin(1)[near], minlength=len(demos_mm))
    return float(near.mean()), int((per_demo >= HIT_SHARE * len(samples_mm)).sum())


def main(argv=None) -> int:
    from fardp.data.windows import ACTION_L, add_wrench_noise
    from fardp.data.windows import build_windows, to_torch
    from fardp.experiment import load_stage1

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--ckpt", required=True, help="Stage 1 checkpoint")
    p.add_argument("--data", required=True, help="the demos it was trained on")
    p.add_argument("--layouts", "--episodes", type=int, default=8, dest="layouts", help="layouts to probe [8]")
    p.add_argument("--samples", type=int, default=64, help="samples per window [64]")
    p.add_argument("--dim", type=int, default=1, help="action coordinate (0 x, 1 y, 2 z) [1]")
    p.add_argument("--bin-mm", type=float, default=20.0, help="histogram bin width in mm [20]")
    p.add_argument("--ddim-steps", type=int, default=None,
                   help="DDIM steps of the samples [the checkpoint's model.diffusion.ddim_steps]")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    model, nz, cfg, _ = load_stage1(args.ckpt)
    w = build_windows(cfg, args.data, "train")
    steps = args.ddim_steps or cfg.model.diffusion.ddim_steps
    edges = np.arange(-160, 160 + args.bin_mm, args.bin_mm)
    rows = []
    for group in layout_groups(w)[:args.layouts]:
        window = w.batch(np.full(args.samples, group[0]), nz)
        b = to_torch(window)
        a_K = torch.randn(b[ACTION_L].shape, generator=torch.Generator().manual_seed(0))
        v = sample_last_step(model, nz, b, a_K, steps, args.dim)
        # 2. the same samples with a new realisation of the sensor's own white noise on the wrench
        fresh = to_torch(add_wrench_noise(window, cfg.sim.wrench_noise_std, nz, np.random.default_rng(1)))
        v2 = sample_last_step(model, nz, fresh, a_K, steps, args.dim)
        demos = [1000 * float(w.arrays[ACTION_L][e][-1, args.dim]) for e in group]  # raw arrays are in m
        near, hit = near_and_hit(v, demos)
        near2, hit2 = near_and_hit(v2, demos)
        hist = np.histogram(v, bins=edges)[0]
        rows.append({"window": group[0], "demos_mm": [round(d, 1) for d in demos], "histogram": hist.tolist(),
                     "near_frac": near, "demos_hit": hit, "shift_mm_fresh_wrench_noise": float(np.median(np.abs(v2 - v))),
                     # every sample with its own noise draw: lanes keyed on the wrench noise spread out here
                     "histogram_fresh_wrench_noise": np.histogram(v2, bins=edges)[0].tolist(),
                     "near_frac_fresh_wrench_noise": near2, "demos_hit_fresh_wrench_noise": hit2})
        print(f"window {group[0]:5d}  demos {' '.join(f'{d:6.0f}' for d in sorted(demos))} mm | "
              + " ".join(f"{h:2d}" for h in hist) + f" | near {near:.2f}, hit {hit}/{len(demos)}"
              + f" | fresh noise: near {near2:.2f}, hit {hit2}/{len(demos)}")
    print("bin starts (mm):" + " ".join(f"{x:5.0f}" for x in edges[:-1]))
    n_demos = sum(len(r["demos_mm"]) for r in rows)
    summary = {"near_frac": float(np.mean([r["near_frac"] for r in rows])),
               "demos_hit_frac": sum(r["demos_hit"] for r in rows) / n_demos,
               "near_frac_fresh_wrench_noise": float(np.mean([r["near_frac_fresh_wrench_noise"] for r in rows])),
               "demos_hit_frac_fresh_wrench_noise": sum(r["demos_hit_fresh_wrench_noise"] for r in rows) / n_demos,
               "median_shift_mm_fresh_wrench_noise": float(np.median([r["shift_mm_fresh_wrench_noise"] for r in rows]))}
    print(f"near a demonstrated value (< {NEAR_MM:.0f} mm): {summary['near_frac']:.2f}; demonstrated values hit: "
          f"{summary['demos_hit_frac']:.2f}; median move with fresh wrench noise: "
          f"{summary['median_shift_mm_fresh_wrench_noise']:.1f} mm; with fresh noise per sample: near "
          f"{summary['near_frac_fresh_wrench_noise']:.2f}, hit {summary['demos_hit_frac_fresh_wrench_noise']:.2f}")
    print(json.dumps({"benchmark": "first_chunk_modes", "ckpt": args.ckpt, "ddim_steps": steps, "bins_mm": edges.tolist(), "rows": rows,
                      "summary": summary}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
