"""A Stage 1 learning curve on development seeds: every snapshot of one Stage 1 run, evaluated in one or more
ways, summarised per snapshot (successes, failure categories, lanes, whether the trial reached the object),
with one JSONL per (snapshot, evaluation) in the per-trial format of the tables (fardp.eval.trial_rows).

A budget is chosen on curves like this one, never on the final block. The run and its evaluations are made
with the ordinary commands; a snapshot is a copy of the run's stage1.pt as the loop writes it:

    fardp pipeline --task dual_box_flip --out runs/box --stages demos,stage1 stage1.optim.ckpt_every=1000 ...
    # copy runs/box/stage1/stage1.pt to runs/box/snaps/<step>/stage1/stage1.pt after each checkpoint
    fardp eval --policy runs/box/snaps/<step> --task dual_box_flip --trials 40 --seed-start 10000 \\
        --latency profile --mode l --out runs/box/snaps/<step>/eval_l
    python benchmarks/studies/snapshot_curve.py runs/box --out benchmarks/studies/results/box_stage1_curve/box60 \\
        --note "60 four-lane demos, Stage 1 10000 steps"

Each ``SNAPS/<step>/eval_<name>/`` folder of saved trials becomes ``OUT/<step>_<name>.jsonl``; ``OUT.json``
holds the curve and the run's config, demos hash and commit.
"""
from __future__ import annotations

import argparse
import collections
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))


def summarize(trials) -> dict:
    cats = collections.Counter(t.failure_category or "success" for t in trials)
    # a trial that knocked a front block never got to the object; the lane is where the path crossed the row
    return {"n": len(trials), "k": cats.pop("success", 0), "failures": dict(sorted(cats.items())),
            "knocked_front_block": cats.get("knocked_front_block", 0),
            "lanes": dict(sorted(collections.Counter(t.lane or "none" for t in trials).items())),
            "seeds": sorted(t.seed for t in trials)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run", help="Stage 1 run folder with snaps/<step>/eval_<name>/ folders of saved trials")
    p.add_argument("--out", required=True, help="OUT folder for the JSONL files; the curve goes to OUT.json")
    p.add_argument("--note", default="", help="what the run is (stored with the curve)")
    p.add_argument("--commit", default=None, help="the commit the run and its evaluations ran at [this checkout's]")
    args = p.parse_args(argv)

    from fardp.data.episodes import dataset_hash
    from fardp.records import load_trials
    from fardp.eval.trial_rows import trial_row, write_cell
    from fardp.experiment import load_run_config
    from fardp.config import to_dict
    from fardp.provenance import code_commit

    run, out = Path(args.run), Path(args.out)
    cfg = load_run_config(run)
    demos = run / "demos" / "demos.zarr"
    done = json.loads((run / "stage1" / "DONE.json").read_text()) if (run / "stage1" / "DONE.json").exists() else {}
    head = {"run": str(run), "note": args.note, "commit": args.commit or code_commit(), "task": None,
            "demos_hash": dataset_hash(demos),
            "stage1_steps": cfg.stage1.optim.steps, "stage1_finished": bool(done), "config": to_dict(cfg)}
    curve = []
    for snap in sorted((d for d in (run / "snaps").iterdir() if d.name.isdigit()), key=lambda d: int(d.name)):
        for ev in sorted(snap.glob("eval_*")):
            trials = sorted(load_trials(ev), key=lambda t: t.seed)
            if not trials:
                continue
            head["task"] = trials[0].task
            name = ev.name.removeprefix("eval_")
            write_cell(out / f"{snap.name}_{name}.jsonl", {**head, "step": int(snap.name), "evaluation": name,
                                                          "config": None},
                       [trial_row(t, f"stage1@{snap.name}:{name}") for t in trials])
            curve.append({"step": int(snap.name), "evaluation": name, **summarize(trials)})
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps({**head, "curve": curve}, indent=1) + "\n")
    print(f"{'step':>6} {'eval':<14} {'success':>8} {'knocked':>8}  failures")
    for c in curve:
        print(f"{c['step']:>6} {c['evaluation']:<14} {c['k']:>3}/{c['n']:<4} {c['knocked_front_block']:>8}  "
              f"{c['failures']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
