"""The re-test's report as markdown, read off committed files only: a results file (``fardp.eval.results_file``),
the per-trial JSONL of its cells and its compute file. docs/results.md holds the report between two marker lines,
and a test regenerates it, so every number in that block comes from a committed file.

    python benchmarks/results_report.py                          # print the block (retest_v4.json)
    python benchmarks/results_report.py --write docs/results.md  # replace the block in the doc
    python benchmarks/results_report.py --check docs/results.md  # exit 1 when the doc's block is stale

The block has a chart of every cell's success with its interval (docs/img/<results stem>_success.svg, written
beside the doc), Tables I-III and the ablations (k/n, Wilson 95%, median charged step), the verdicts of
the paper's claims (the text ``fardp-lab campaign verdicts`` prints for the imported campaign), failures and lanes
per cell (Fig. 8), sigma before and in contact (Fig. 9), the compute per row, and the cells still missing.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from benchmarks import doc_block  # noqa: E402
from benchmarks.success_chart import chart  # noqa: E402
from fardp.eval.results_file import ResultsFile  # noqa: E402
from fardp.eval.tables import LABELS, TABLES, TASK_COLUMNS, TASKS, all_rows, cell_text  # noqa: E402

DEFAULT_RESULTS = REPO / "benchmarks" / "results" / "retest_v4.json"
FAILURES = ["overload", "knocked", "timeout", "lost contact", "other"]
LANES = ["left", "middle_left", "middle_right", "right"]
TABLE_ROWS = all_rows()  # every row of the tables, in order


def begin_marker(results: Path) -> str:
    return f"<!-- report of {_rel(results)}: written by benchmarks/results_report.py, do not edit by hand -->"


END_MARKER = "<!-- end of report -->"


def _rel(path: Path) -> str:
    try:
        return str(Path(path).resolve().relative_to(REPO))
    except ValueError:
        return str(path)


def _cell(s: dict | None) -> str:
    return "–" if s is None else cell_text(s["k"], s["n"])


def _charged(s: dict) -> float | None:
    return s.get("latency_charged_median_ms", s.get("latency_median_ms"))


def tables(results: dict) -> list[str]:
    out = []
    for title, rows in TABLES.items():
        out += ["", f"**{title}**", "",
                "| row | " + " | ".join(TASK_COLUMNS[t] for t in TASKS) + " | pooled | median step (charged) |",
                "| --- " * (len(TASKS) + 3) + "|"]
        for m in rows:
            per = [results.get(m, {}).get(t) for t in TASKS]
            have = [s for s in per if s]
            k, n = sum(s["k"] for s in have), sum(s["n"] for s in have)
            pooled = "–" if not n else f"{100 * k / n:.1f}%" + ("" if len(have) == len(TASKS) else "*")
            lat = [_charged(s) for s in have if _charged(s) is not None]
            step = f"{np.mean(lat):.1f} ms" if lat else "–"
            out.append(f"| {LABELS[m]} | " + " | ".join(_cell(s) for s in per) + f" | {pooled} | {step} |")
    out += ["", "Cells: successes/trials (Wilson 95% interval). Pooled: over the tasks the row has; `*` where it "
            "lacks a task, so not comparable with a full row. Median step: the median control-step latency "
            "charged from the latency profile, averaged over the row's tasks."]
    return out


def _rows_of(store: ResultsFile, s: dict) -> list[dict] | None:
    """A cell's per-trial rows; None for a row that keeps k/n only (protocol v1). A trials file that the row
    names but the folder lacks is an error: the report would otherwise print numbers no committed file holds."""
    from fardp.eval.trial_rows import read_cell

    f = s.get("trials_file")
    if not f:
        return None
    if not (store.path.parent / f).exists():
        raise SystemExit(f"{store.path}: a row names {f}, which is not there")
    return read_cell(store.path.parent / f)[1]


def failure_kind(r: dict) -> str:
    """The failure column of one failed trial (overload is the harness's `other` with detail `excess_force`)."""
    cat = r["failure_category"]
    if cat == "other":
        return "overload" if r.get("failure_detail") == "excess_force" else "other"
    return {"knocked_front_block": "knocked", "lost_contact": "lost contact"}.get(cat, cat)


def trials_of(store: ResultsFile) -> dict[tuple[str, str], list[dict] | None]:
    """(row, task) -> the cell's per-trial rows, each JSONL read once for every table that needs it."""
    return {(m, t): _rows_of(store, s) for m, per in store.results.items() for t, s in per.items()}


def failures_and_lanes(store: ResultsFile, trials_by_cell: dict) -> list[str]:
    out = ["", "| task | row | successes | " + " | ".join(FAILURES) + " | lanes L / ML / MR / R | lanes covered |",
           "| --- " * (5 + len(FAILURES)) + "|"]
    for t in TASKS:
        for m in _row_order(store.results):
            s = store.results[m].get(t)
            if s is None:
                continue
            trials = trials_by_cell[(m, t)]
            kinds = None if trials is None else [failure_kind(r) for r in trials if not r["success"]]
            counts = ["–"] * len(FAILURES) if kinds is None else [kinds.count(key) for key in FAILURES]
            lanes = s.get("lanes") or {}
            out.append(f"| {TASK_COLUMNS[t]} | {LABELS.get(m, m)} | {s['k']}/{s['n']} | "
                       + " | ".join(map(str, counts)) + " | " + " / ".join(str(lanes.get(x, 0)) for x in LANES)
                       + f" | {sum(lanes.get(x, 0) > 0 for x in LANES)} |")
    out += ["", "Failures are counted from the per-trial JSONL (overload: the harness's `other` with detail "
            "`excess_force`; other: any other `other`); – where the row keeps k/n only. Lanes: the lane each "
            "trial took before contact, over the trials that reached contact (Fig. 8)."]
    return out


def sigma(store: ResultsFile, trials_by_cell: dict) -> list[str]:
    out = ["", "| task | row | trials with both | median σ before contact | median σ in contact | "
               "median difference |", "| --- " * 6 + "|"]
    for t in TASKS:
        for m in _row_order(store.results):
            both = [r for r in (trials_by_cell.get((m, t)) or [])
                    if r.get("sigma_pre_contact_mean") is not None and r.get("sigma_in_contact_mean") is not None]
            if not both:
                continue
            pre = np.array([r["sigma_pre_contact_mean"] for r in both])
            con = np.array([r["sigma_in_contact_mean"] for r in both])
            out.append(f"| {TASK_COLUMNS[t]} | {LABELS.get(m, m)} | {len(both)} | {np.median(pre):.2f} | "
                       f"{np.median(con):.2f} | {np.median(con - pre):+.2f} |")
    out += ["", "σ is the disagreement of the sampled chunks that the indicator thresholds (Fig. 9), the mean "
            "over the steps of one trial before and in contact."]
    return out


def compute(store: ResultsFile, extra: dict) -> list[str]:
    """What each cell cost and at which commit it was finished. Training is the measured time (the row's own
    ``train_s`` plus the compute file's ``earlier_s``, steps timed on a run that was stopped and resumed); the parts
    nobody timed are the compute file's ``estimated_s``, estimated at the pace measured on the same run. The
    compute file's free-text notes stay in that file."""
    out = ["", "| task | row | finished at | trained (s) | not timed, estimated (s) | evaluated (s) | core-hours | "
               "how it was made |", "| --- " * 8 + "|"]
    total = 0.0
    for t in TASKS:
        for m in _row_order(store.results):
            s = store.results[m].get(t)
            if s is None:
                continue
            x = (extra.get(t) or {}).get(m) or {}
            parts = [float(s.get("train_s") or 0) + float(x.get("earlier_s", 0)), float(x.get("estimated_s", 0)),
                     float(s.get("eval_s") or 0)]
            hours = sum(parts) / 3600
            total += hours
            out.append(f"| {TASK_COLUMNS[t]} | {LABELS.get(m, m)} | `{s.get('commit')}` | "
                       + " | ".join(f"{p:,.0f}" for p in parts) + f" | {hours:.2f} | {_how(s, x)} |")
    out += ["", f"In all, {total:.1f} core-hours for these cells (one core each, one torch thread, the other core "
            "busy). A row that uses another's training counts only its own work. Estimates and the parts of each "
            "cell are in the compute file beside the results file."]
    return out


def _how(cell: dict, extra: dict) -> str:
    how = []
    if extra.get("shares"):
        how.append(f"uses {LABELS[extra['shares']]}'s training")
    if r := cell.get("resumed"):
        how.append(f"resumed from a {r['stage'].replace('stage', 'Stage ')} checkpoint at step {r['step']:,}, "
                   f"trained at `{r['commit']}`")
    if extra.get("earlier_s"):
        how.append(f"trained includes {float(extra['earlier_s']):,.0f} s timed in an earlier run of its training")
    return "; ".join(how) or "trained and evaluated in one run"


def missing(results: dict) -> list[str]:
    gaps = [f"{TASK_COLUMNS[t]} {LABELS[m]}" for t in TASKS for m in TABLE_ROWS if t not in results.get(m, {})]
    return ["", "Cells still missing: " + ("; ".join(gaps) if gaps else "none") + "."]


def _row_order(results: dict) -> list[str]:
    """The tables' rows in their order, then any other row of the file (so none is left out of the report)."""
    return [m for m in dict.fromkeys(TABLE_ROWS + sorted(results)) if m in results]


def chart_name(results_path: Path) -> str:
    """The chart's path relative to the doc: docs/img/<results stem>_success.svg beside docs/results.md."""
    return f"img/{Path(results_path).stem}_success.svg"


def success_chart(results_path: Path) -> str:
    store = ResultsFile.read(results_path)
    return chart(store.results, TABLE_ROWS, LABELS, TASKS, TASK_COLUMNS)


def report(results_path: Path, compute_path: Path | None = None) -> str:
    store = ResultsFile.read(results_path)
    d = store.data
    compute_path = compute_path or results_path.with_name(results_path.stem + "_compute.json")
    extra = json.loads(compute_path.read_text()) if compute_path.exists() else {}
    per_task = "".join(f"; {TASK_COLUMNS[t]} also `{' '.join(o)}`" for t, o in (d.get("task_overrides") or {}).items())
    demos = ", ".join(f"{TASK_COLUMNS[t]} `{h[:8]}…`" for t, h in (d.get("demos") or {}).items())
    lines = [begin_marker(results_path), "",
             f"From `{_rel(results_path)}`: protocol {d.get('protocol')}, preset `{d.get('preset')}`, "
             f"{d.get('trials')} trials per cell on the {d.get('block')} block, latency {d.get('latency')}, "
             f"overrides `{' '.join(d.get('overrides') or [])}`{per_task}. Demos: {demos}."]
    lines += ["", f"![Success per row and task, with Wilson 95% intervals]({chart_name(results_path)})"]
    lines += tables(store.results)
    lines += ["", f"**Verdicts** (`fardp-lab campaign verdicts {results_path.stem}` prints the same for the imported "
              "campaign)",
              "", "```", store.verdicts(TASKS).strip("\n"), "```"]
    trials_by_cell = trials_of(store)
    lines += ["", "**Failures and lanes per cell**"] + failures_and_lanes(store, trials_by_cell)
    lines += ["", "**σ before and in contact**"] + sigma(store, trials_by_cell)
    lines += ["", "**Compute per row**"] + compute(store, extra)
    lines += missing(store.results) + ["", END_MARKER]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("results", nargs="?", type=Path, default=DEFAULT_RESULTS,
                   help=f"a committed results file [{_rel(DEFAULT_RESULTS)}]")
    p.add_argument("--compute", type=Path, help="compute file [RESULTS's stem + _compute.json, if it exists]")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--write", type=Path, metavar="DOC", help="replace the report's block in DOC")
    g.add_argument("--check", type=Path, metavar="DOC", help="exit 1 if DOC's block differs from the report")
    args = p.parse_args(argv)
    if not args.results.exists():
        raise SystemExit(f"{args.results}: no such results file")
    block = report(args.results, args.compute)
    if not (args.write or args.check):
        print(block, end="")
        return 0
    doc_path = args.write or args.check
    doc = doc_path.read_text()
    new = doc_block.replace(doc, block, begin_marker(args.results), END_MARKER)
    svg_path, svg = doc_path.parent / chart_name(args.results), success_chart(args.results)
    if args.check:
        if new != doc or not svg_path.exists() or svg_path.read_text() != svg:
            print(f"{doc_path}: the report of {_rel(args.results)} (or its chart {svg_path}) is stale; run "
                  f"benchmarks/results_report.py --write {doc_path}", file=sys.stderr)
            return 1
        return 0
    svg_path.parent.mkdir(parents=True, exist_ok=True)
    svg_path.write_text(svg)
    doc_path.write_text(new)
    print(f"{doc_path}: report of {_rel(args.results)} written, chart {svg_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
