"""End to end on one task: demos -> stage1 -> stage2 -> stage3 -> eval, with the issue-4 quality numbers.

Prints one JSON line: each stage's wall time, success over 20 held-out seeds (k/n, Wilson 95%), the
pre-contact lanes over 40 trials, and the mean indicator sigma before vs in contact (paper Fig. 9). Then the
two samplers alone on the first ``--contrasts`` seeds (mode l: Stage 1 with DDIM; mode h: the Stage 3 student),
which say which phase fails when FA-RDP does. Stages are resumable: rerunning with the same --out continues where it stopped.

    python benchmarks/e2e_button.py --out runs/e2e-button [--preset cpu-small] [--task dual_button_press] [key=value ...]

--calibrate TAUS sweeps the indicator threshold after Stage 3, as `fardp calibrate --write` does, on held-out seeds
20000+ (disjoint from the demos' layouts and from the evaluation's 10000+), and evaluates with the best tau. An
evaluation made with another tau (say, before calibrating) is kept beside it as eval-tau<TAU>/ and redone.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from fardp.eval.trial_rows import first_contact_time
from fardp.vocabulary.tasks import BUTTON_PRESS


def sigma_by_contact(records) -> dict:
    """Mean sigma of the policy calls made before the first contact vs those made while in contact."""
    pre, contact = [], []
    for r in records:
        if "sigma" not in r.traces or "contact" not in r.traces:
            continue
        s, c = r.traces["sigma"], r.traces["contact"]
        touching = c.values[np.clip(np.searchsorted(c.t, s.t, side="right") - 1, 0, len(c.t) - 1)] > 0.5
        pre += list(s.values[s.t < first_contact_time(r)])
        contact += list(s.values[touching])
    return {"sigma_pre_contact_mean": float(np.mean(pre)) if pre else None,
            "sigma_in_contact_mean": float(np.mean(contact)) if contact else None,
            "n_calls_pre": len(pre), "n_calls_contact": len(contact)}


def modes_before_contact(records) -> dict:
    """Which sampler chose the lane. Per trial: the mode of the first call, and the share of the calls before
    the first contact made in mode l; outcomes are grouped by the first call's mode. Alg. 1 wants the
    ambiguous approach sampled in mode l (paper Fig. 9), and a one-step mode-h chunk drawn there can average
    lanes into a block."""
    from fardp.eval.evaluate import summarize
    from fardp.records import MODES

    by_first, shares = {}, []
    for r in records:
        if "mode" not in r.traces or "contact" not in r.traces or not len(r.traces["mode"].t):
            continue
        m = r.traces["mode"]
        pre = m.values[m.t < first_contact_time(r)]
        if len(pre):
            shares.append(float(np.mean(pre == MODES["l"])))
        by_first.setdefault("l" if m.values[0] == MODES["l"] else "h", []).append(r)
    outcomes = {}
    for mode, group in sorted(by_first.items()):
        s = summarize(group)
        outcomes[mode] = {key: s[key] for key in ("n", "k", "failures")}
    return {"pre_contact_l_share_mean": float(np.mean(shares)) if shares else None, "by_first_mode": outcomes}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True)
    ap.add_argument("--preset", default="cpu-small")
    ap.add_argument("--task", default=BUTTON_PRESS)
    ap.add_argument("--trials", type=int, default=40, help="held-out trials; success is reported over the first 20 too")
    ap.add_argument("--contrasts", type=int, default=20, help="trials of mode l and of mode h alone (0: none) [20]")
    ap.add_argument("--calibrate", metavar="TAUS", default=None,
                    help="comma-separated taus to sweep after stage 3; evaluate with the best (default: stage 2's tau)")
    ap.add_argument("--calibrate-trials", type=int, default=60,
                    help="held-out trials per tau; 20 picked noise on the button (README) [60]")
    ap.add_argument("overrides", nargs="*")
    args = ap.parse_args(argv)
    taus = parse_taus(args.calibrate) if args.calibrate else None
    calibration = None

    from fardp.eval.evaluate import summarize
    from fardp.eval.press import press_facts, summarize_press
    from fardp.records import load_trials
    from fardp.pipeline import STAGE_ORDER, JobSpec, StageHooks, run_stage

    spec = JobSpec(task=args.task, preset=args.preset, overrides=[f"eval.trials={args.trials}", *args.overrides])
    out = Path(args.out)
    walls = {}
    for stage in STAGE_ORDER:
        t0 = time.perf_counter()
        last = [0.0]

        def metrics(m, stage=stage):  # a line every ~30 s so a long run shows where it is
            if time.perf_counter() - last[0] > 30:
                last[0] = time.perf_counter()
                print(f"[e2e] {stage} step {m.get('step')} loss {m.get('loss', float('nan')):.4f} "
                      f"{m.get('samples_per_s', 0):.0f} samples/s", flush=True)

        if stage == "eval" and taus:
            calibration = calibrate_tau(out, args.task, taus, args.calibrate_trials)
            walls["calibrate"] = calibration.get("wall_s", 0.0)
        res = run_stage(stage, spec, out, StageHooks(on_log=print, on_metrics=metrics))
        walls[stage] = res.get("wall_s", time.perf_counter() - t0)
        print(f"[e2e] {stage} done ({walls[stage]:.0f} s)", flush=True)
    records = sorted(load_trials(out / "eval" / "trials"), key=lambda r: r.seed)
    first20 = summarize(records[:20])
    all_ = summarize(records)
    print(json.dumps({"benchmark": "e2e", "task": args.task, "preset": args.preset, "stage_wall_s": walls,
                      "success_first20": {k: first20[k] for k in ("k", "n", "success_rate", "wilson95")},
                      "success_all": {k: all_[k] for k in ("k", "n", "success_rate", "wilson95")},
                      "lanes_all": all_["lanes"], "lanes_covered": sum(v > 0 for v in all_["lanes"].values()),
                      "failures": all_["failures"], "latency_median_ms": all_["latency_median_ms"],
                      "tau": res.get("tau"), "calibration": calibration_summary(calibration) if calibration else None,
                      **sigma_by_contact(records), "modes_before_contact": modes_before_contact(records),
                      "press": summarize_press([press_facts(r) for r in records]),
                      "contrasts": contrasts(out, args.task, [r.seed for r in records[:args.contrasts]])}))


def parse_taus(text: str) -> list[float]:
    from fardp.commands.calibrate import parse_taus as parse

    return parse(text, "--calibrate")


def calibrate_tau(run_dir: Path, task: str, taus: list[float], trials: int) -> dict:
    """Sweep tau on held-out seeds (reusing a finished sweep of the same taus and seeds), write
    RUN/calibration.json as `fardp calibrate --write` does, and set aside an evaluation made with another tau."""
    import shutil

    from fardp.commands.calibrate import SEED_START, sweep, write_calibration
    from fardp.vocabulary.runtime import CALIBRATION_FILE
    from fardp.pipeline import stage_done
    from fardp.experiment import load_run_config

    path = run_dir / CALIBRATION_FILE
    seeds = [SEED_START + i for i in range(trials)]
    old = json.loads(path.read_text()) if path.exists() else {}
    if old.get("taus") == taus and old.get("seeds") == seeds:
        print(f"[e2e] calibrate: already done (tau = {old['tau']})", flush=True)
        result = old
    else:
        t0 = time.perf_counter()
        latency = load_run_config(run_dir).eval.latency_s  # the evaluation's latency model (None: measured)
        rows = sweep(run_dir, task, taus, seeds, latency, progress=False)
        result = write_calibration(run_dir, task, taus, seeds, rows, wall_s=time.perf_counter() - t0)
        for r in rows:
            print(f"[e2e] calibrate tau {r['tau']:g}: {r['k']}/{r['n']}  h-share {r['h_share']:.2f}", flush=True)
        print(f"[e2e] calibrate: tau = {result['tau']:g}", flush=True)
    done = stage_done(run_dir, "eval")
    if done is not None and done.get("tau") != result["tau"]:
        aside = run_dir / f"eval-tau{done.get('tau', 'unrecorded')}"
        shutil.rmtree(aside, ignore_errors=True)
        (run_dir / "eval").rename(aside)
        print(f"[e2e] the evaluation made with tau {done.get('tau', '(unrecorded)')} is now {aside.name}/; redoing it",
              flush=True)
    return result


def calibration_summary(c: dict) -> dict:
    """The sweep as the JSON line reports it: the chosen tau, the seed range and k/n per tau."""
    return {"tau": c["tau"], "seeds": [c["seeds"][0], c["seeds"][-1]],
            "sweep": [{k: r[k] for k in ("tau", "k", "n", "h_share")} for r in c["sweep"]]}


def contrasts(run_dir: Path, task: str, seeds: list[int]) -> dict:
    """k/n and failure categories of each sampler alone, on the same first seeds as FA-RDP."""
    from fardp.eval.evaluate import evaluate, sim_config_for, summarize
    from fardp.policies.fardp.runtime import FARDPPolicy
    from fardp.experiment import load_run_config

    if not seeds:
        return {}
    cfg = load_run_config(run_dir)
    result = {}
    for mode in ("l", "h"):
        recs = evaluate(lambda: FARDPPolicy.from_run(run_dir, mode_policy=mode), task, seeds,  # noqa: B023
                        sim_config_for(cfg.sim, cfg.model.obs), cfg.eval.latency_s, method=f"fardp-{mode}",
                        out_dir=run_dir / f"eval-{mode}", progress=False)
        s = summarize(recs)
        result[mode] = {"k": s["k"], "n": s["n"], "failures": s["failures"]}
        print(f"[e2e] mode {mode} alone: {s['k']}/{s['n']}", flush=True)
    return result


if __name__ == "__main__":
    main()
