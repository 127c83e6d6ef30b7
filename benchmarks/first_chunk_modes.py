"""Does Stage 1 sample the demonstrated modes? Draws N mode-l samples (DDIM, eta = 0) of the first chunk of
the first training window of several episodes and prints a histogram of one action coordinate at the chunk's
last step, next to the demonstrated value. With four lanes per layout (``demos.lanes_per_layout=4``) a model
that has the four modes shows four clusters; a blob around 0 means it has not learned them.

    python benchmarks/first_chunk_modes.py --ckpt runs/x/stage1/stage1.pt --data runs/x/demos/demos.zarr
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def main(argv=None) -> int:
    from fardp.data.windows import ACTION_L, WRENCH_L
    from fardp.training.stage1 import build_windows, load_stage1, to_torch

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--ckpt", required=True, help="Stage 1 checkpoint")
    p.add_argument("--data", required=True, help="the demos it was trained on")
    p.add_argument("--episodes", type=int, default=6, help="episodes to probe [6]")
    p.add_argument("--samples", type=int, default=64, help="samples per window [64]")
    p.add_argument("--dim", type=int, default=1, help="action coordinate (0 x, 1 y, 2 z) [1]")
    p.add_argument("--bin-mm", type=float, default=20.0, help="histogram bin width in mm [20]")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    model, nz, cfg, _ = load_stage1(args.ckpt)
    w = build_windows(cfg, args.data, "train")
    edges = np.arange(-160, 160 + args.bin_mm, args.bin_mm)
    rows = []
    for e in w.episode_start[:args.episodes]:
        b = to_torch(w.batch(np.full(args.samples, e), nz))
        with torch.no_grad():
            ctx = model.encode_slow(b)
            fctx = model.encode_force(ctx, b[WRENCH_L], "l")
            a_K = torch.randn(b[ACTION_L].shape, generator=torch.Generator().manual_seed(0))
            x = model.sample(fctx, a_K, "l", cfg.model.diffusion.ddim_steps)
        v = 1000 * nz.unnormalize("action", x).numpy()[:, -1, args.dim]
        demo = 1000 * float(nz.unnormalize("action", b[ACTION_L]).numpy()[0, -1, args.dim])
        hist = np.histogram(v, bins=edges)[0]
        rows.append({"window": int(e), "demo_mm": round(demo, 1), "histogram": hist.tolist()})
        print(f"window {e:5d}  demo {demo:7.1f} mm | " + " ".join(f"{h:2d}" for h in hist))
    print("bin starts (mm):" + " ".join(f"{x:5.0f}" for x in edges[:-1]))
    print(json.dumps({"benchmark": "first_chunk_modes", "ckpt": args.ckpt, "bins_mm": edges.tolist(), "rows": rows}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
