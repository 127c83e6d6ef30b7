"""Do a policy's chunks follow the demonstrations in contact? (issue 21: "the in-contact chunks against the demos'")

Every observation window of the demos is given to FA-RDP's networks exactly as the demonstration saw it (its
slow observation, and the wrench it measured along the chunk), and the chunk they sample is compared with the
chunk the demonstrator commanded, over the part a control loop executes (the h_e steps after "now" plus the
latency steps). This is open loop: it asks whether the networks reproduce the demonstrator on its own states,
apart from any drift of a closed-loop trial. The windows are split by the measured force at "now":

- **free**: |F| below ``--free-n`` (sensor noise is 0.2 N), the approach;
- **contact**: |F| above ``--contact-n``, pressing on and turning the object.

The push error along +x is reported signed (a target short of the demonstrator's presses less): on the
simulated carriage (1,000 N/m, force compensation 1e-4 m/N) 1 mm of target is about 0.9 N of press, and the
box tolerates 2.5 N above the force that holds it up.

For each network and phase it reports the median position error of the commanded targets (mm), the rotation
error (degrees), the angle between the commanded and the sampled motion over the span (does the policy move
the way the demonstrator did?), and, as the scale of each, the same errors of "hold the current pose". Since
the action tokens attend causally (to their own and earlier force tokens and actions), sampling the whole
chunk gives each action what the consistent control loop gives it at its own step.

    python benchmarks/studies/contact_chunks.py benchmarks/checkpoints/dual_box_flip/fardp \\
        --data runs/retest/dual_box_flip/demos.zarr --out benchmarks/studies/results/box_contact_chunks.json

It also counts the demos' windows in contact whose executed span holds the demonstrator's retract (more than
20 mm back from the furthest push), as the windows were trained and with ``data.end_at_retract``.

Rows: ``mode_l`` (Stage 1, DDIM at 10 Hz), ``hf_alone`` (Stage 1, one call at k = K at 30 Hz) and
``hf_distilled`` (Stage 3's student) when the folder holds Stage 3. Splits: ``train`` (the demos Stage 1 fitted)
and ``calib`` (the held-out 20%, layouts it never saw).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

MIN_MOTION_MM = 2.0  # below this the demonstrated motion has no direction worth comparing


def executed_span(tm, mode: str) -> slice:
    """Chunk indices a control loop executes: from the newest action at "now" (now + latency) for h_e steps."""
    first = tm.now_index(mode) + tm.latency(mode)
    return slice(first, first + tm.exec_steps(mode))


def rotation_deg(a6: np.ndarray, b6: np.ndarray) -> np.ndarray:
    """Angle (degrees) between the rotations of two (..., 6) 6D rotations."""
    from fardp.geometry import rot6d_to_mat

    ra, rb = rot6d_to_mat(a6), rot6d_to_mat(b6)
    cos = (np.einsum("...ij,...ij->...", ra, rb) - 1.0) / 2.0
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def chunk_errors(pred: np.ndarray, demo: np.ndarray) -> dict[str, np.ndarray]:
    """Per window: mean position error (mm), mean rotation error (deg) and the angle (deg) between the net
    displacements over the span; pred, demo (N, T, 9) relative actions in m (rows of the span only)."""
    pos = 1000 * np.linalg.norm(pred[..., :3] - demo[..., :3], axis=-1).mean(1)
    rot = rotation_deg(pred[..., 3:], demo[..., 3:]).mean(1)
    dp, dd = 1000 * (pred[:, -1, :3] - pred[:, 0, :3]), 1000 * (demo[:, -1, :3] - demo[:, 0, :3])
    moving = np.linalg.norm(dd, axis=-1) >= MIN_MOTION_MM
    cos = np.sum(dp * dd, -1) / np.maximum(np.linalg.norm(dp, axis=-1) * np.linalg.norm(dd, axis=-1), 1e-9)
    angle = np.where(moving, np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))), np.nan)
    # signed along +x, the push direction: in contact a target short of the demonstrator's presses less
    x = 1000 * (pred[..., 0] - demo[..., 0]).mean(1)
    return {"pos_mm": pos, "rot_deg": rot, "direction_deg": angle, "x_mm": x}


def hold_pose(demo: np.ndarray) -> np.ndarray:
    """"Stay where you are": zero translation and the identity rotation, relative to the pose at t0."""
    hold = np.zeros_like(demo)
    hold[..., 3], hold[..., 7] = 1.0, 1.0  # 6D rotation of the identity: its first two columns
    return hold


def sample_chunks(model, nz, batch: dict, mode: str, steps: int, seed: int, size: int = 256) -> np.ndarray:
    """The chunk sampled for every window of ``batch`` (normalised numpy), unnormalised: (N, H, 9)."""
    import torch

    from fardp.data.windows import ACTION_H, ACTION_L, WRENCH_H, WRENCH_L, to_torch

    key, wkey = (ACTION_H, WRENCH_H) if mode == "h" else (ACTION_L, WRENCH_L)
    g = torch.Generator().manual_seed(seed)
    n = len(batch[key])
    out = []
    with torch.no_grad():
        for i in range(0, n, size):
            b = to_torch({k: v[i:i + size] for k, v in batch.items()})
            a_K = torch.randn(b[key].shape, generator=g)
            ctx = model.encode_slow(b)
            x = model.sample(model.encode_force(ctx, b[wkey], mode), a_K, mode, steps)
            out.append(nz.unnormalize("action", x).numpy().astype(np.float64))
    return np.concatenate(out)


def phase_of(windows, free_n: float, contact_n: float) -> np.ndarray:
    """'free', 'contact' or '' (in between) per window, from the measured force at the window's "now"."""
    from fardp.data.windows import WRENCH_H

    tm = windows.timing
    now = tm.force_warmup + tm.now_index("h")  # the 30 Hz force token at t0 (warm-up samples come first)
    f = np.linalg.norm(windows.arrays[WRENCH_H][:, now, :3], axis=-1)
    return np.where(f < free_n, "free", np.where(f > contact_n, "contact", ""))


def summarize(errs: dict[str, np.ndarray], mask: np.ndarray) -> dict:
    out = {"windows": int(mask.sum())}
    for k, v in errs.items():
        v = v[mask]
        v = v[~np.isnan(v)]
        out[k] = round(float(np.median(v)), 2) if len(v) else None
        if k == "x_mm" and len(v):  # the spread of the push error, and how often it is worth a newton or more
            out["x_mm_p10"], out["x_mm_p90"] = (round(float(q), 2) for q in np.percentile(v, [10, 90]))
            out["x_over_1mm"] = round(float(np.mean(np.abs(v) > 1.0)), 3)
        if k == "direction_deg":
            out["direction_windows"] = int(len(v))
    return out


def compare(w, idx: np.ndarray, nets: dict, nz, phase: np.ndarray, seed: int, label: str = "") -> dict:
    """Per network and phase, the errors of its chunks against the demonstrated ones on windows ``idx`` of ``w``.
    ``nets`` maps a row name to (network, mode, sampler steps); ``phase`` is phase_of for those windows."""
    from fardp.data.windows import ACTION_H, ACTION_L

    tm = w.timing
    batch = w.batch(idx, nz)
    rows = {}
    for name, (net, mode, steps) in nets.items():
        span = executed_span(tm, mode)
        demo = w.arrays[ACTION_H if mode == "h" else ACTION_L][idx][:, span].astype(np.float64)
        pred = sample_chunks(net, nz, batch, mode, steps, seed)[:, span]
        errs, still = chunk_errors(pred, demo), chunk_errors(hold_pose(demo), demo)
        rows[name] = {}
        for ph in ("free", "contact"):
            m = phase == ph
            rows[name][ph] = summarize(errs, m) | {"hold_pos_mm": summarize(still, m)["pos_mm"],
                                                   "hold_rot_deg": summarize(still, m)["rot_deg"]}
        print(f"{label:5s} {name:12s} " + "  ".join(
            f"{ph}: {r['windows']} windows, {r['pos_mm']} mm (hold {r['hold_pos_mm']}), {r['rot_deg']} deg "
            f"(hold {r['hold_rot_deg']}), direction {r['direction_deg']} deg, x {r['x_mm']} mm "
            f"[{r.get('x_mm_p10')}, {r.get('x_mm_p90')}], |x| > 1 mm {r.get('x_over_1mm')}"
            for ph, r in rows[name].items()),
            flush=True)
    return rows


def retract_share(w, phase: np.ndarray) -> dict:
    """How many of the demos' windows in contact have the demonstrator's retract in their executed span: the
    span's last target more than 5 / 20 mm behind its furthest along +x (every demonstrator pushes along +x;
    its retract after the hold goes 30 mm back, the step from its push to its hold about 1 mm)."""
    from fardp.data.windows import ACTION_H

    span = executed_span(w.timing, "h")
    x = 1000 * w.arrays[ACTION_H][:, span, 0]
    back = x.max(1) - x[:, -1]
    c = phase == "contact"
    return {"windows": int(len(w)), "contact_windows": int(c.sum()),
            "back_over_5mm": round(float((back[c] > 5).mean()), 3) if c.any() else None,
            "back_over_20mm": round(float((back[c] > 20).mean()), 3) if c.any() else None}


def demo_retract(w, cfg, data: Path, split: str, free_n: float, contact_n: float) -> dict:
    """retract_share of a split's windows ``w`` as the policy was trained on them, and with data.end_at_retract."""
    import dataclasses

    from fardp.data.windows import WindowDataset, split_episodes
    from fardp.data.episodes import EpisodeDataset

    out = {"as_trained": retract_share(w, phase_of(w, free_n, contact_n))}
    ds = EpisodeDataset(data)
    dcfg = dataclasses.replace(cfg.data, end_at_retract=True)
    cut = WindowDataset(ds, split_episodes(ds.names, dcfg)[split], cfg.model.timing, dcfg, obs=cfg.model.obs)
    out["end_at_retract"] = retract_share(cut, phase_of(cut, free_n, contact_n))
    return out


def measure(policy: Path, data: Path, splits: list[str], max_windows: int, free_n: float, contact_n: float,
            seed: int) -> dict:
    from fardp.data.windows import build_windows
    from fardp.experiment import config_from_stored
    from fardp.policies.weights import load_network
    from fardp.rundir import RunDir

    rd = RunDir(policy)
    teacher, nz, _, ck = load_network(rd.find("stage1"))
    cfg = config_from_stored(ck["config"])
    nets = {"mode_l": (teacher, "l", cfg.model.diffusion.ddim_steps), "hf_alone": (teacher, "h", 1)}
    if (p := rd.find_optional("stage3")) is not None:
        nets["hf_distilled"] = (load_network(p)[0], "h", 1)
    tm = cfg.model.timing
    result = {"policy": str(policy), "free_below_n": free_n, "contact_above_n": contact_n, "seed": seed,
              "span": {m: [executed_span(tm, m).start, executed_span(tm, m).stop] for m in ("l", "h")},
              "splits": {}}
    rng = np.random.default_rng(seed)
    for split in splits:
        w = build_windows(cfg, data, split)
        idx = np.arange(len(w))
        if len(idx) > max_windows:  # an even subsample of the windows, the same for every network
            idx = np.sort(rng.choice(idx, max_windows, replace=False))
        rows = compare(w, idx, nets, nz, phase_of(w, free_n, contact_n)[idx], seed, split)
        result["splits"][split] = {"episodes": len(w.episodes), "windows": int(len(idx)), "rows": rows,
                                   "demo_retract": demo_retract(w, cfg, data, split, free_n, contact_n)}
        print(f"{split:5s} demos' contact windows with the retract in their executed span: "
              + ", ".join(f"{k} {v['back_over_20mm']} (> 20 mm) of {v['contact_windows']}"
                          for k, v in result["splits"][split]["demo_retract"].items()), flush=True)
    return result


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("policy", help="an FA-RDP run or exported weights folder (stage1/, optionally stage3/)")
    p.add_argument("--data", required=True, help="the demos it was trained on (demos.zarr)")
    p.add_argument("--splits", default="train,calib", help="demo splits to measure on [train,calib]")
    p.add_argument("--max-windows", type=int, default=3000, help="windows per split, evenly subsampled [3000]")
    p.add_argument("--free-n", type=float, default=1.0, help="a window is 'free' below this force at now, N [1]")
    p.add_argument("--contact-n", type=float, default=3.0, help="and 'contact' above this one, N [3]")
    p.add_argument("--seed", type=int, default=0, help="seed of the subsample and the initial noise [0]")
    p.add_argument("--out", default=None, help="write the result as JSON here")
    args = p.parse_args(argv)
    import torch

    from fardp.provenance import code_commit
    from fardp.data.episodes import dataset_hash

    torch.set_num_threads(1)
    res = measure(Path(args.policy), Path(args.data), args.splits.split(","), args.max_windows, args.free_n,
                  args.contact_n, args.seed)
    res.update(benchmark="contact_chunks", demos_hash=dataset_hash(args.data), commit=code_commit())
    if args.out:
        Path(args.out).write_text(json.dumps(res, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
