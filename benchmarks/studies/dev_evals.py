"""Evaluations of one policy on development seeds, kept as files: one JSONL per evaluation in the per-trial format
of the tables (fardp.eval.trial_rows), and one summary JSON (successes, failure categories, knocks, lanes).

Settings are chosen on evaluations like these, never on the final block; keeping them as files lets a
document quote them. The evaluations are made with the ordinary command:

    fardp eval --policy runs/box_dev/weights --task dual_box_flip --trials 40 --seed-start 10000 \\
        --latency profile --mode adaptive --out runs/box_dev/eval_adaptive
    python benchmarks/studies/dev_evals.py runs/box_dev/weights runs/box_dev/eval_* \\
        --out benchmarks/studies/results/box_family_dev --demos runs/retest/dual_box_flip/demos.zarr --note "..."

Each ``eval_<name>/`` folder of saved trials becomes ``OUT/<name>.jsonl``; ``OUT.json`` holds the summaries with
the policy's config, its demos' hash and the commit.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("policy", help="the run or weights folder that was evaluated")
    p.add_argument("evals", nargs="+", help="folders of saved trials (fardp eval --out), named eval_<name>")
    p.add_argument("--out", required=True, help="OUT folder for the JSONL files; the summary goes to OUT.json")
    p.add_argument("--demos", default=None, help="the demos the policy was trained on (their sha256 is recorded)")
    p.add_argument("--note", default="", help="what the policy is (stored with the summary)")
    p.add_argument("--commit", default=None, help="the commit the evaluations ran at [this checkout's]")
    args = p.parse_args(argv)

    from fardp.provenance import code_commit
    from benchmarks.studies.snapshot_curve import summarize
    from fardp.config import to_dict
    from fardp.data.episodes import dataset_hash
    from fardp.records import load_trials
    from fardp.eval.trial_rows import trial_row, write_cell
    from fardp.experiment import load_run_config

    out = Path(args.out)
    head = {"policy": args.policy, "note": args.note, "commit": args.commit or code_commit(),
            "demos_hash": dataset_hash(Path(args.demos)) if args.demos else None,
            "config": to_dict(load_run_config(Path(args.policy)))}
    summaries = []
    for ev in map(Path, args.evals):
        trials = sorted(load_trials(ev), key=lambda t: t.seed)
        if not trials:
            raise SystemExit(f"{ev}: no saved trials")
        name = ev.name.removeprefix("eval_")
        taus = sorted({t.info.get("tau") for t in trials if t.info.get("tau") is not None})
        write_cell(out / f"{name}.jsonl", {**head, "task": trials[0].task, "evaluation": name, "config": None},
                   [trial_row(t, trials[0].method) for t in trials])
        summaries.append({"evaluation": name, "method": trials[0].method, "task": trials[0].task, "tau": taus,
                          **summarize(trials)})
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps({**head, "evaluations": summaries}, indent=1) + "\n")
    for s in summaries:
        print(f"{s['evaluation']:<16} {s['k']:>3}/{s['n']:<4} knocked {s['knocked_front_block']:>3}  {s['failures']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
