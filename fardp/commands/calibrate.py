"""fardp calibrate: sweep the indicator threshold tau on held-out episodes and keep the best."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from fardp.commands.tasks import add_task_argument, task_of

HELP = "sweep the indicator threshold tau on held-out sim episodes; --write stores the best for the run"
DESCRIPTION = """Calibrate FA-RDP's mode threshold tau for one task.

  fardp calibrate --policy runs/button --task dual_button_press --taus 2.5,3.5,5,8,12 --write

Each tau runs the same held-out seeds (20000+, disjoint from demos and from `fardp eval`'s default
seeds). The best success rate wins (ties: the larger share of control steps in the high-frequency mode).
--write saves {"tau": ...} to RUN/calibration.json, which a later evaluation then uses (unless a --tau
flag or the run's runtime.tau is set).

Use many trials per tau: one policy on the button scored 9 to 13 of the same 20 seeds in five evaluations
(the measured latency alone differs), and 20-trial sweeps picked thresholds that did worse over 100 seeds.
60 trials per tau take about 45 s each with cpu-small on this project's CPU."""


from fardp.seeds import CALIBRATION
from fardp.vocabulary.runtime import CALIBRATION_FILE  # read back by settle_runtime as a τ source

SEED_START = CALIBRATION.start  # the calibration block: disjoint from the demos (0+), development and final blocks


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--policy", required=True, help="run folder with stage1/stage2/stage3 checkpoints")
    add_task_argument(p)
    p.add_argument("--taus", default="1.5,2.5,3.5,5,8", help="comma-separated thresholds [1.5,2.5,3.5,5,8]")
    p.add_argument("--trials", type=int, default=60, help="trials per tau [60]")
    p.add_argument("--seed-start", type=int, default=SEED_START)
    p.add_argument("--latency", default=None,
                   help="'measured', 'profile' (the committed latency profile, protocol v2) or seconds [a weights "
                        "folder's eval_latency (its manifest), else measured]")
    p.add_argument("--write", action="store_true", help="store the best tau in RUN/calibration.json")
    p.add_argument("--quiet", action="store_true")


def sweep(run_dir: Path, task: str, taus: list[float], seeds: list[int], latency, progress=True) -> list[dict]:
    import numpy as np

    from fardp.config import to_dict
    from fardp.eval.evaluate import evaluate, sim_config_for, summarize
    from fardp.experiment import load_run_config
    from fardp.policies.fardp.model import FARDPModel
    from fardp.policies.registry import build_policy
    from fardp.policies.runtime_config import settle_runtime, with_runtime

    cfg = load_run_config(run_dir)
    method = FARDPModel.METHOD
    rows = []
    for tau in taus:
        # each τ as a flag over the run's other runtime options, on one thread as `fardp eval` runs it
        settled = settle_runtime(method, run_dir, cfg, {"tau": tau, "threads": 1})
        recs = evaluate(lambda: build_policy(method, run_dir, cfg, **settled.options()), task, seeds,  # noqa: B023
                        sim_config_for(cfg.sim, cfg.model.obs), latency, method=f"{method}-tau{tau}",
                        config=to_dict(with_runtime(cfg, settled)), progress=progress, profile_method=method)
        s = summarize(recs)
        h_share = [float(np.mean(r.traces["mode"].values)) for r in recs if "mode" in r.traces]
        rows.append({"tau": tau, "k": s["k"], "n": s["n"], "success_rate": s["success_rate"],
                     "h_share": float(np.mean(h_share)) if h_share else 0.0, "lanes": s["lanes"]})
    return rows


def parse_taus(text: str, what: str = "--taus") -> list[float]:
    """Comma-separated thresholds, each above 1 (sigma = 1 + exp(s) > 1, so a tau <= 1 always picks h)."""
    try:
        taus = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise SystemExit(f"{what}: {text!r} is not a comma-separated list of numbers") from None
    if not taus or min(taus) <= 1.0:
        raise SystemExit(f"{what}: give at least one tau, each above 1 (sigma = 1 + exp(s) > 1)")
    return taus


def best_row(rows: list[dict]) -> dict:
    """The best success rate; ties go to the larger share of high-frequency steps (the faster, reactive mode)."""
    return max(rows, key=lambda r: (r["success_rate"], r["h_share"]))


def write_calibration(run_dir: Path, task: str, taus: list[float], seeds: list[int], rows: list[dict],
                      **extra) -> dict:
    """Store the sweep and its best tau in RUN/calibration.json (atomically: a policy may be loading it)."""
    from fardp.seeds import refuse_final

    refuse_final(seeds, "a calibration")
    result = {"task": task, "tau": best_row(rows)["tau"], "taus": taus, "seeds": seeds, "sweep": rows, **extra}
    path = Path(run_dir) / CALIBRATION_FILE
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(result, indent=1))
    tmp.replace(path)
    return result


def _folder_latency(run_dir: Path):
    """Without --latency: a committed weights folder's latency model (its manifest's eval_latency), else None
    (measured, as before)."""
    from fardp.commands.eval import committed_latency
    from fardp.rundir import read_manifest

    return committed_latency(read_manifest(run_dir))


def run(args) -> int:
    task_of(args, "calibrate")
    taus = parse_taus(args.taus, "fardp calibrate: --taus")
    run_dir = Path(args.policy)
    from fardp.eval.latency import parse_latency
    from fardp.seeds import refuse_final

    seeds = [args.seed_start + i for i in range(args.trials)]
    try:
        refuse_final(seeds, "fardp calibrate")  # tau is a setting: never chosen on the final tables' seeds
        latency = parse_latency(args.latency) if args.latency is not None else _folder_latency(run_dir)
    except ValueError as e:
        raise SystemExit(str(e)) from None
    rows = sweep(run_dir, args.task, taus, seeds, latency, progress=not args.quiet)
    best = best_row(rows)
    print(f"{'tau':>6} {'success':>9} {'h-share':>8}  lanes")
    for r in rows:
        mark = " *" if r is best else ""
        print(f"{r['tau']:6.2f} {r['k']:4d}/{r['n']:<4d} {r['h_share']:8.2f}  {r['lanes']}{mark}")
    if args.write:
        write_calibration(run_dir, args.task, taus, seeds, rows)
        print(f"wrote tau = {best['tau']} to {run_dir / CALIBRATION_FILE}")
    return 0
