"""The networks of one replicate cell side by side, from the committed files only: per row, block and training
seed, the successes, the calibrated τ, the charged step (the mean of each trial's mean step, the median of its
median step, as in the reports' latency tables), how
the failures split, and how often two networks gave the same outcome on the same seed. The notebook pages on the
replicate campaign quote it (docs/notebook/2026-12-24-replicates-*.md).

    python benchmarks/studies/replicate_networks.py dual_switch_toggle --rows fardp,hf_distilled,hf_alone

Seed 0's final cell of a row on a re-test network holds the re-test's trials (``retest_v4.json``, written into the
campaign's folder by benchmarks/seed0_cells.py); they predate the per-trial mean charged step, so its mean reads "–".
"""
from __future__ import annotations

import argparse
import itertools
import sys
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from benchmarks.replicates_report import CELLS  # noqa: E402

BLOCKS = ("final", "confirmation")


def network_rows(task: str, row: str, block: str, cells: Path = CELLS) -> dict[int, list]:
    """training seed -> the per-trial rows of that network's cell (for seed 0's final block of a row whose seed-0
    network is the re-test's, the re-test's trials, which the campaign's folder holds: benchmarks/seed0_cells.py)."""
    from benchmarks.replicates_report import committed_cells
    from fardp.eval.trial_rows import read_cell

    out = {seed: read_cell(path)[1] for (t, r, seed), path in committed_cells(block, cells).items()
           if (t, r) == (task, row)}
    return {s: rows for s, rows in sorted(out.items()) if rows}


def _failure(r: dict) -> str:
    cat = r.get("failure_category") or "?"
    return f"{cat}:{r['failure_detail']}" if cat == "other" and r.get("failure_detail") else cat


def _statistic(trials: list[dict], field: str, statistic: str) -> str:
    from fardp.eval.stats import distribution

    v = distribution(r.get(field) for r in trials)[statistic]
    return "–" if v is None else f"{v:.1f}"


def report(task: str, rows: list[str]) -> str:
    from fardp.eval.stats import networks_agree
    from fardp.eval.tables import LABELS

    lines = ["| row | block | training seed | successes | τ | mean step (ms) | median step (ms) | failures |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    agree = ["| row | block | Cochran's Q across the networks | same outcome, per pair of networks |",
             "| --- | --- | --- | --- |"]
    for row in rows:
        for block in BLOCKS:
            nets = network_rows(task, row, block)
            for seed, trials in nets.items():
                fails = Counter(_failure(r) for r in trials if not r["success"])
                mean = _statistic(trials, "latency_charged_mean_ms", "mean")
                median = _statistic(trials, "latency_charged_median_ms", "median")
                lines.append(f"| {LABELS.get(row, row)} | {block} | {seed} | {sum(r['success'] for r in trials)}/"
                             f"{len(trials)} | {'–' if trials[0].get('tau') is None else trials[0]['tau']} | "
                             f"{mean} | {median} | {', '.join(f'{k} {v}' for k, v in fails.most_common())} |")
            outcomes = {s: {r["seed"]: r["success"] for r in t} for s, t in nets.items()}
            q = networks_agree(outcomes)
            pairs = [f"{a}–{b}: {sum(outcomes[a][s] == outcomes[b][s] for s in outcomes[a] if s in outcomes[b])}"
                     for a, b in itertools.combinations(outcomes, 2)]
            agree.append(f"| {LABELS.get(row, row)} | {block} | "
                         f"{'–' if q.pvalue is None else f'Q = {q.statistic:.1f}, p = {q.pvalue:.2g}'} | "
                         f"{', '.join(pairs) or '–'} |")
    return "\n".join(lines + [""] + agree)


def main(argv=None) -> int:
    from fardp.vocabulary.tasks import TASK_LABELS

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("task", choices=sorted(TASK_LABELS))
    p.add_argument("--rows", default="fardp,hf_distilled,hf_alone", help="comma-separated rows of the campaign")
    args = p.parse_args(argv)
    print(report(args.task, [r for r in args.rows.split(",") if r]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
