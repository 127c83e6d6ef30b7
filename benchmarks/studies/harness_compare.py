"""Read folders of trial records (from ``fardp eval --out``) made by two harnesses on the
same checkpoints and seeds, and report what each harness did to the slow loop and the outcome.

    python benchmarks/studies/harness_compare.py old=runs/old/trials_fardp new=runs/pv2/switch/trials/fardp \\
        --jsonl-dir benchmarks/studies/results/harness_compare

Per folder: k/n with its Wilson interval, the sim time between slow ticks (median and 90th percentile), the share of
control steps that repeated the chunk index of the step before (a slow loop driven by a count of calls, run
past its horizon), and the median charged and measured latency. Between the first folder and each other one:
McNemar's exact test on the seeds both ran. ``--jsonl-dir`` also writes each folder's per-trial rows
(``fardp.eval.trial_rows``) so the comparison can be committed and re-read.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))


def slow_loop_facts(records) -> dict:
    gaps, repeats, steps = [], 0, 0
    for r in records:
        tick, idx = r.traces.get("slow_tick"), r.traces.get("chunk_index")
        if tick is None or idx is None:
            continue
        t_ticks = tick.t[tick.values > 0.5]
        gaps += list(np.diff(t_ticks))
        same_chunk = tick.values[1:] < 0.5  # a step inside the chunk of the step before
        repeats += int(np.sum(same_chunk & (np.diff(idx.values) <= 0)))
        steps += int(np.sum(same_chunk))
    return {"refresh_median_s": float(np.median(gaps)) if gaps else None,
            "refresh_p90_s": float(np.percentile(gaps, 90)) if gaps else None,
            "repeated_index_share": repeats / steps if steps else None}


def main(argv=None) -> int:
    from fardp.records import load_trials
    from fardp.eval.stats import mcnemar_paired, wilson
    from fardp.eval.trial_rows import trial_row, write_cell

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("folders", nargs="+", metavar="LABEL=FOLDER")
    p.add_argument("--jsonl-dir", default=None, help="write LABEL.jsonl per folder here")
    p.add_argument("--header", default="{}", help="JSON merged into each JSONL header (commit, checkpoints, ...)")
    args = p.parse_args(argv)
    cells, out = {}, []
    for spec in args.folders:
        label, _, folder = spec.partition("=")
        recs = sorted(load_trials(folder), key=lambda r: r.seed)
        rows = [trial_row(r) for r in recs]
        cells[label] = {r["seed"]: r["success"] for r in rows}
        k, n = sum(r["success"] for r in rows), len(rows)
        lo, hi = wilson(k, n)
        charged = [r["latency_charged_median_ms"] for r in rows if r["latency_charged_median_ms"] is not None]
        measured = [r["latency_measured_median_ms"] for r in rows if r["latency_measured_median_ms"] is not None]
        line = {"label": label, "k": k, "n": n, "wilson95": [round(lo, 3), round(hi, 3)],
                **{key: (round(v, 4) if isinstance(v, float) else v) for key, v in slow_loop_facts(recs).items()},
                "latency_charged_median_ms": float(np.median(charged)) if charged else None,
                "latency_measured_median_ms": float(np.median(measured)) if measured else None}
        if args.jsonl_dir:
            header = {"label": label, "folder": folder, **json.loads(args.header)}
            write_cell(Path(args.jsonl_dir) / f"{label}.jsonl", header, rows)
        out.append(line)
        print(json.dumps(line))
    first = args.folders[0].partition("=")[0]
    for label in list(cells)[1:]:
        pr = mcnemar_paired(cells[first], cells[label])
        if pr is not None:
            print(json.dumps({"paired": f"{first} vs {label}", "seeds": pr.n, f"only_{first}": pr.b,
                              f"only_{label}": pr.c, "mcnemar_p": float(f"{pr.pvalue:.3g}")}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
