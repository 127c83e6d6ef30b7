"""How fast must a policy react in contact? The scripted demonstrator, slowed down to a policy's rate.

The demonstrator presses until the object gives way, judged from the wrench, then holds. Here it runs
at a chosen control rate (a new target every 1/hz s, held until the next) and pays a fixed inference
latency per call, through the same latency-faithful harness as every policy. Its success at 10 Hz
(mode l's action rate) against 30 Hz (mode h's) says whether the task needs the high-frequency mode in
contact, as the paper claims of its real tasks. Prints one JSON line per (rate, latency).

    python benchmarks/studies/press_reactivity.py [--task dual_button_press] [--trials 20] [--rates 30,10]
        [--latencies 0,0.026]
"""
from __future__ import annotations

import argparse
import json
from collections import Counter


def run(task: str, hz: float, latency: float, seeds: list[int], env=None) -> Counter:
    from fardp.eval.press import outcome_key
    from fardp.sim.rollout import rollout
    from fardp.sim.config import SimConfig
    from fardp.sim.demonstrator import ScriptedDemonstrator
    from fardp.sim.env import make_env

    env = env or make_env(task, SimConfig(cameras=False))
    counts: Counter = Counter()
    for s in seeds:
        demo = ScriptedDemonstrator(env, seed=s, hz=hz)
        counts[outcome_key(rollout(demo, env, latency=latency, seed=s, method=f"scripted-{hz:g}hz"))] += 1
    return counts


def main(argv=None) -> None:
    from fardp.seeds import DEVELOPMENT
    from fardp.vocabulary.tasks import BUTTON_PRESS

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default=BUTTON_PRESS)
    ap.add_argument("--trials", type=int, default=20, help="trials per setting [20]")
    ap.add_argument("--seed-start", type=int, default=DEVELOPMENT.start,
                    help=f"first trial seed [{DEVELOPMENT.start}, the development block]")
    ap.add_argument("--rates", default="30,10", help="demonstrator control rates in Hz, comma-separated [30,10]")
    ap.add_argument("--latencies", default="0,0.026", help="fixed inference latencies in s [0,0.026]")
    args = ap.parse_args(argv)
    from fardp.sim.config import SimConfig
    from fardp.sim.env import make_env

    env = make_env(args.task, SimConfig(cameras=False))
    seeds = list(range(args.seed_start, args.seed_start + args.trials))
    for hz in (float(r) for r in args.rates.split(",")):
        for lat in (float(x) for x in args.latencies.split(",")):
            c = run(args.task, hz, lat, seeds, env)
            print(json.dumps({"benchmark": "press_reactivity", "task": args.task, "hz": hz, "latency_s": lat,
                              "success": c["success"], "n": len(seeds), "outcomes": dict(c)}), flush=True)


if __name__ == "__main__":
    main()
