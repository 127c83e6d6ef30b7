"""The physics-shift table (issue 42): FA-RDP, HF-distilled alone and ImplicitRDP from the committed weights, on the
confirmation block with every hidden parameter drawn above its training range (``fardp eval --physics-shift``)
and, on the same seeds, inside it; paired seed for seed.

The trials are made by the library's own command, one cell per call (HF-distilled alone evaluates FA-RDP's
folder, as the re-test did)::

    fardp eval --policy benchmarks/checkpoints/TASK/FOLDER --method ROW --task TASK --trials 100 \\
        --seed-start 40000 --physics-shift S --out TRIALS/TASK/ROW/shift_S --quiet

This script only turns those trial folders into committed per-trial JSONL and the generated table:

    python benchmarks/physics_shift_table.py collect TRIALS --commit HASH     # -> benchmarks/results/physics_shift_v1/
    python benchmarks/physics_shift_table.py report --write docs/physics_shift.md

A cell is written only when it holds every seed of the block; the table shows a task only when all of its
cells are there. "Short of the actuation force": a trial that failed as a timeout or lost_contact after making
contact (the trace's contact flag), never made its object give way, and never pushed (peak of the 30 Hz
contact-force trace) as hard as its object's actuation force (``ContactTask.actuation_force`` of the parameters
it drew): it pressed too softly.
"""
from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from fardp.seeds import CONFIRMATION  # noqa: E402

RESULTS = REPO / "benchmarks" / "results" / "physics_shift_v1"
ROWS = {"fardp": "fardp", "hf_distilled": "fardp", "implicit_rdp": "implicit_rdp"}  # row -> committed folder
SHIFTS = (0.0, 0.3)  # the in-range reference and the shift of the table
# the failures a press too soft ends in: the time ran out, or the tool let go, before the object gave way (an
# obstacle knocked, an overload or a press on the wrong part are failures of another kind)
SOFT_FAILURES = ("timeout", "lost_contact")
BEGIN = "<!-- physics-shift table: written by benchmarks/physics_shift_table.py report, do not edit by hand -->"
END = "<!-- end of physics-shift table -->"


def cell_path(root: Path, task: str, row: str, shift: float) -> Path:
    return Path(root) / task / f"{row}_shift{shift:g}.jsonl"


def _trial_folder(trials: Path, task: str, row: str, shift: float) -> Path:
    return Path(trials) / task / row / f"shift_{shift:g}"


def extra_fields(record, task) -> dict:
    """How a trial ended, in the project's vocabulary, and how hard it pushed against what its object needed."""
    import numpy as np

    from fardp.eval.press import first_time, outcome_key

    tr = record.traces
    touched = first_time(tr["contact"].t, tr["contact"].values) is not None
    gave_way = first_time(tr["event"].t, tr["event"].values) is not None
    peak = float(np.max(tr["contact_force"].values)) if len(tr["contact_force"].values) else 0.0
    need = float(task.actuation_force(record.info["params"]))
    key = outcome_key(record)
    short = key in SOFT_FAILURES and touched and not gave_way and peak < need
    return {"outcome": record.outcome, "outcome_key": key, "touched": touched,
            "gave_way": gave_way, "peak_contact_force_n": peak, "actuation_force_n": need,
            "short_of_actuation_force": bool(short)}


def collect(trials: Path, out: Path, commit: str, ran_from: str | None = None) -> list[Path]:
    """Write the JSONL of every complete cell under ``trials``; returns the files written."""
    from fardp.eval.latency import LatencyProfile
    from fardp.eval.trial_rows import trial_row, write_cell
    from fardp.experiment import load_run_config
    from fardp.records import load_trials
    from fardp.rundir import read_manifest
    from fardp.eval.tables import TASKS
    from fardp.sim.tasks import get_task

    profile = LatencyProfile.load(None).sha256()
    written = []
    for task_name in TASKS:
        task = get_task(task_name)
        for row, folder_name in ROWS.items():
            folder = REPO / "benchmarks" / "checkpoints" / task_name / folder_name
            manifest = read_manifest(folder)
            train_seed = load_run_config(folder).stage1.optim.seed
            for shift in SHIFTS:
                src = _trial_folder(trials, task_name, row, shift)
                records = sorted(load_trials(src), key=lambda r: r.seed) if src.exists() else []
                if [r.seed for r in records] != CONFIRMATION.seeds(CONFIRMATION.size):
                    print(f"{task_name} {row} shift {shift:g}: {len(records)} of {CONFIRMATION.size} trials, not written")
                    continue
                if {r.info["physics_shift"] for r in records} != {shift}:
                    raise SystemExit(f"{src}: trials of another physics shift")
                rows = [{**trial_row(r, row), "row": row, "train_seed": train_seed, "commit": commit,
                         **extra_fields(r, task)} for r in records]
                header = {"task": task_name, "row": row, "method": row, "block": CONFIRMATION.name,
                          "seeds": [CONFIRMATION.start, CONFIRMATION.stop - 1], "physics_shift": shift,
                          "policy": str(folder.relative_to(REPO)), "weights_commit": manifest["commit"],
                          "weights": manifest["files"], "train_seed": train_seed, "commit": commit,
                          "ran_from": ran_from, "latency": "profile", "latency_profile_sha256": profile,
                          "tau": records[0].info.get("tau"),
                          "command": f"fardp eval --policy {folder.relative_to(REPO)} --method {row} --task "
                                     f"{task_name} --trials 100 --seed-start {CONFIRMATION.start} "
                                     f"--physics-shift {shift:g}"}
                written.append(write_cell(cell_path(out, task_name, row, shift), header, rows))
    return written


def _pct(k: int, n: int) -> str:
    from fardp.eval.stats import wilson

    lo, hi = wilson(k, n)
    return f"{k}/{n} [{100 * lo:.0f}–{100 * hi:.0f}%]"


def _failures(rows: list[dict]) -> str:
    counts = Counter(r["outcome_key"] for r in rows if not r["success"])
    return ", ".join(f"{k} {v}" for k, v in counts.most_common()) or "none"


def _median_ratio(rows: list[dict]) -> str:
    import numpy as np

    r = [x["peak_contact_force_n"] / x["actuation_force_n"] for x in rows
         if x["outcome_key"] in SOFT_FAILURES and x["touched"]]
    return f"{np.median(r):.2f}" if r else "–"


def _paired_line(label: str, col: str, a: list[dict], b: list[dict]) -> str:
    from fardp.eval.stats import mcnemar_paired

    k0, k1 = sum(r["success"] for r in a), sum(r["success"] for r in b)
    paired = mcnemar_paired({(r["task"], r["seed"]): r["success"] for r in a},
                            {(r["task"], r["seed"]): r["success"] for r in b})
    return (f"| {label} | {col} | {_pct(k0, len(a))} | {_pct(k1, len(b))} | {paired.b} : {paired.c} | "
            f"{paired.pvalue:.3g} |")


def report(root: Path) -> str:
    """The generated block: per row and task, in-range vs shifted (Wilson 95%), McNemar on the paired seeds, and
    how the trials failed."""
    from fardp.eval.tables import LABELS, TASK_COLUMNS
    from fardp.eval.trial_rows import read_cell

    lines = [BEGIN, ""]
    table = ["| row | task | in range (S = 0) | shifted (S = 0.3) | only in range : only shifted | McNemar p |",
             "| --- | --- | --- | --- | --- | --- |"]
    fails = ["| row | task | failures in range | failures shifted | short of the actuation force (in range → shifted) "
             "| timeouts' and lost contacts' median peak push / actuation force (in range → shifted) |",
             "| --- | --- | --- | --- | --- | --- |"]
    missing, commits, pooled = [], set(), {row: ([], []) for row in ROWS}
    for task, col in TASK_COLUMNS.items():
        paths = {(row, s): cell_path(root, task, row, s) for row in ROWS for s in SHIFTS}
        if not all(p.exists() for p in paths.values()):
            missing.append(col)
            continue
        for row in ROWS:
            (h0, a), (h1, b) = (read_cell(paths[row, s]) for s in SHIFTS)
            commits |= {h0["commit"], h1["commit"]}
            pooled[row][0].extend(a)
            pooled[row][1].extend(b)
            table.append(_paired_line(LABELS[row], col, a, b))
            short = [sum(r["short_of_actuation_force"] for r in rows) for rows in (a, b)]
            ratio = [_median_ratio(rows) for rows in (a, b)]
            fails.append(f"| {LABELS[row]} | {col} | {_failures(a)} | {_failures(b)} | {short[0]} → {short[1]} | "
                         f"{ratio[0]} → {ratio[1]} |")
    if len(missing) < len(TASK_COLUMNS):  # McNemar over every (task, seed) pair of a row
        for row, (a, b) in pooled.items():
            table.append(_paired_line(LABELS[row], f"pooled, {len(a)} pairs", a, b))
    lines.append(f"Confirmation block {CONFIRMATION.start}–{CONFIRMATION.stop - 1}, the same seeds in both columns; "
                 f"committed float16 weights (benchmarks/checkpoints), latency profile, commit "
                 f"{', '.join(sorted(commits)) or '–'}; per-trial JSONL in `benchmarks/results/physics_shift_v1/`.")
    lines += ["", *table, "", *fails, ""]
    if len(missing) < len(TASK_COLUMNS):
        from fardp.eval.latency_stats import latency_table

        lines += [*latency_table({row: a for row, (a, _) in pooled.items()}, "Charged latency of the in-range "
                                 "trials (latency profile; each figure over the row's trials, pooled over tasks"), ""]
    if missing:
        lines += [f"Not run: {', '.join(missing)} (no complete cells).", ""]
    lines.append(END)
    return "\n".join(lines)


def write_block(doc: Path, block: str) -> None:
    from benchmarks import doc_block

    doc.write_text(doc_block.replace(doc.read_text(), block, BEGIN, END))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("collect", help="trial folders -> committed JSONL cells")
    c.add_argument("trials", type=Path)
    c.add_argument("--commit", required=True, help="the commit the trials ran at")
    c.add_argument("--ran-from", default=None, help="where the trials ran, when not from a checkout of --commit")
    c.add_argument("--out", type=Path, default=RESULTS)
    r = sub.add_parser("report", help="the generated table, from the committed JSONL")
    r.add_argument("--root", type=Path, default=RESULTS)
    r.add_argument("--write", type=Path, default=None, help="replace the generated block of this Markdown file")
    args = p.parse_args(argv)
    if args.cmd == "collect":
        for path in collect(args.trials, args.out, args.commit, args.ran_from):
            print(path)
        return 0
    block = report(args.root)
    if args.write:
        write_block(args.write, block)
    else:
        print(block)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
