"""Control-step latency of FA-RDP's samplers at batch 1 on this CPU (cpu-small network by default).

Prints one JSON line with median and p99 (ms) of: the slow tick (slow encoding + sigma + noise), the
distilled high-frequency step (one call), the low-frequency step (DDIM-k), and a fixed-frequency
multi-step step (ImplicitRDP-style: DDIM-k at every 30 Hz control step), plus the speed-up of the
distilled step over the multi-step one and the targets of issue 4. Weights are random: latency does
not depend on them.

    python benchmarks/inference_latency.py [--preset cpu-small] [--repeats 3] [--obs lowdim|images]
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch


def build(preset: str, obs: str):
    from fardp.data.windows import Normalizer
    from fardp.experiment import load_experiment
    from fardp.policies.fardp.indicator import IndicatorHead
    from fardp.policies.fardp.model import FARDPModel

    cfg = load_experiment(preset, [f"model.obs={obs}"])
    lowdim = 3 if obs == "lowdim" else 0
    torch.manual_seed(0)
    teacher, student = FARDPModel(cfg.model, lowdim_dim=lowdim), FARDPModel(cfg.model, lowdim_dim=lowdim)
    head = IndicatorHead(cfg.model.d_model, cfg.stage2.d_model, cfg.stage2.n_layers, cfg.stage2.n_heads).eval()
    z9, o9 = np.zeros(9), np.ones(9)
    nz = Normalizer({"action": {"shift": z9, "scale": o9}, "proprio": {"shift": z9, "scale": o9},
                     "wrench": {"shift": np.zeros(6), "scale": np.ones(6)},
                     "lowdim": {"shift": np.zeros(3), "scale": np.ones(3)}})
    return cfg, teacher, student, head, nz


def stats(xs: list[float]) -> dict:
    a = np.asarray(xs) * 1e3
    return {"median_ms": round(float(np.median(a)), 3), "p99_ms": round(float(np.percentile(a, 99)), 3), "n": len(a)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--preset", default="cpu-small")
    ap.add_argument("--obs", default="lowdim", choices=["lowdim", "images"])
    ap.add_argument("--repeats", type=int, default=3, help="chunks per sampler")
    ap.add_argument("--threads", type=int, default=1, help="torch threads; at batch 1 one thread is fastest [1]")
    args = ap.parse_args()
    from fardp.data.synthetic import SyntheticObsStream
    from fardp.policies.fardp.runtime import FARDPPolicy

    cfg, teacher, student, head, nz = build(args.preset, args.obs)
    k = cfg.model.diffusion.ddim_steps
    stream = SyntheticObsStream(image_size=cfg.sim.image_size if args.obs == "images" else 0)
    variants = {
        "distilled_h_step": dict(mode_policy="h", student=student, h_steps=1),
        "low_frequency_ddim_step": dict(mode_policy="l"),
        "multi_step_h_step": dict(mode_policy="h", h_steps=k),
    }
    torch.set_num_threads(args.threads)
    out = {"benchmark": "inference_latency", "preset": args.preset, "obs": args.obs, "ddim_steps": k,
           "threads": args.threads, "batch": 1}
    slow = []
    with torch.no_grad():
        for name, kw in variants.items():
            pol = FARDPPolicy(teacher, nz, indicator=head, threads=args.threads, **kw)
            times, t = [], 1.0
            for _ in range(args.repeats):
                chunk_steps = cfg.model.timing.exec_steps(kw["mode_policy"])
                for i in range(chunk_steps):
                    obs = stream.obs(t)
                    if pol.chunk is None or pol.chunk.step >= chunk_steps:
                        t0 = time.perf_counter()
                        pol.chunk = pol.start_chunk(obs)
                        slow.append(time.perf_counter() - t0)
                    c = pol.chunk
                    t0 = time.perf_counter()
                    pol.control_step(c, obs, pol.prefix_length(c, t))
                    times.append(time.perf_counter() - t0)
                    c.step += 1
                    t += c and cfg.model.timing.stride(c.mode) / 30
            out[name] = stats(times[1:])
    out["slow_tick"] = stats(slow[1:])
    h, l, m = out["distilled_h_step"]["median_ms"], out["low_frequency_ddim_step"]["median_ms"], out["multi_step_h_step"]["median_ms"]
    out["speedup_distilled_vs_multi_step"] = round(m / h, 2)
    out["targets"] = {"h_step_le_5ms": h <= 5.0, "l_step_le_33ms": l <= 33.0,
                      "speedup_ge_0.8k": m / h >= 0.8 * k}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
