"""The paper's result tables, assembled from the per-(row, task) success rates.

The rows, their order, their labels and the task columns are the project's one vocabulary
(:mod:`fardp.eval.tables`): Table I (FA-RDP and the main baselines), Table II (indicator-guided switching), Table
III (the high-frequency distillation variants) and the ablations (force input, the paper's Eq. 3 loss), with the
columns Box, Switch, Button as in the docs. A row is a method or a named variant (``fardp_eq3``), never pooled
with its base method. A table is rendered with the rows that have trials; one with fewer than two is left out
(except Table I, which always lists what it has); rows of no table are listed under "Other rows".
"""
from __future__ import annotations

from backend.results.schemas import SuccessRate
from fardp.eval import tables as vocabulary
from fardp.eval.stats import wilson


def _cell(rate: SuccessRate | None) -> dict:
    # the aborted trials are named beside k/n ("3 aborted, not counted"), never dropped without a word
    if rate is None or rate.n == 0:
        return {"k": 0, "n": 0, "rate": None, "ci": None, "aborted": rate.aborted if rate else 0,
                "config_keys": rate.config_keys if rate else [], "mixed_configs": False,
                "train_seeds": rate.train_seeds if rate else [], "mixed_train_seeds": False}
    # a cell that pools trials of more than one config or trained network is flagged, never shown as one silently
    return {"k": rate.k, "n": rate.n, "rate": rate.rate, "ci": [rate.ci_low, rate.ci_high], "aborted": rate.aborted,
            "config_keys": rate.config_keys, "mixed_configs": len(rate.config_keys) > 1,
            "train_seeds": rate.train_seeds, "mixed_train_seeds": len(rate.train_seeds) > 1}


def _row(row: str, by_key: dict[tuple[str, str], SuccessRate], tasks: list[str]) -> dict:
    cells = {task: _cell(by_key.get((row, task))) for task in tasks}
    rates = [c["rate"] for c in cells.values() if c["rate"] is not None]
    k = sum(c["k"] for c in cells.values())
    n = sum(c["n"] for c in cells.values())
    lo, hi = wilson(k, n)
    method = next((r.method for (m, _), r in by_key.items() if m == row), vocabulary.base_method(row))
    # "Avg." as in the paper: the mean of the per-task rates; the pooled k/n and its interval beside it.
    return {"row": row, "method": method, "label": vocabulary.label(row), "cells": cells,
            "average": sum(rates) / len(rates) if rates else None,
            "pooled": {"k": k, "n": n, "ci": [lo, hi] if n else None}}


def build_tables(rates: list[SuccessRate]) -> dict:
    """``{"tasks": [...], "tables": [{id, title, rows}], "lanes": [...]}`` for the rows present: those with a
    trial, also one whose trials were all aborted (its cells say so: a table never reads "no trials" over them)."""
    by_key = {(r.row, r.task): r for r in rates if r.n > 0 or r.aborted > 0}
    present = sorted({m for m, _ in by_key})
    tasks = vocabulary.ordered_tasks({t for _, t in by_key} | set(vocabulary.TASKS))
    tables = []
    for title, rows in vocabulary.TABLES.items():
        table_id = vocabulary.TABLE_IDS[title]
        rows = [m for m in rows if m in present]
        if rows and (table_id == "I" or len(rows) >= 2):
            tables.append({"id": table_id, "title": title, "rows": [_row(m, by_key, tasks) for m in rows]})
    others = [m for m in present if m not in vocabulary.all_rows()]
    if others:
        tables.append({"id": "other", "title": "Other rows", "rows": [_row(m, by_key, tasks) for m in others]})
    lanes = [{"row": r.row, "method": r.method, "task": r.task, "n": r.n, "lanes": r.lanes}
             for r in rates if r.n > 0]
    return {"tasks": [{"name": t, "label": vocabulary.task_label(t)} for t in tasks], "tables": tables,
            "lanes": lanes}


# One row per (table, row, task) of an export, plus the row's Avg. as task "avg" (the paper's column).
TABLE_EXPORT_COLUMNS = ("source", "table", "title", "row", "method", "label", "task", "task_label", "k", "n", "rate",
                        "ci_low", "ci_high", "config_keys", "train_seeds")


def table_rows(built: dict, source: str) -> list[dict]:
    """The tables of :func:`build_tables` as flat rows, in the order the page shows them."""
    labels = {t["name"]: t["label"] for t in built["tasks"]}
    rows = []
    for table in built["tables"]:
        for r in table["rows"]:
            common = {"source": source, "table": table["id"], "title": table["title"], "row": r["row"],
                      "method": r["method"], "label": r["label"]}
            for task, c in r["cells"].items():
                ci = c["ci"] or (None, None)
                rows.append({**common, "task": task, "task_label": labels.get(task, task), "k": c["k"], "n": c["n"],
                             "rate": c["rate"], "ci_low": ci[0], "ci_high": ci[1], "config_keys": c["config_keys"],
                             "train_seeds": c["train_seeds"]})
            pooled = r["pooled"]
            ci = pooled["ci"] or (None, None)
            rows.append({**common, "task": "avg", "task_label": "Avg.", "k": pooled["k"], "n": pooled["n"],
                         "rate": r["average"], "ci_low": ci[0], "ci_high": ci[1]})
    return rows
