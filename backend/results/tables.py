"""The paper's result tables, assembled from the per-(method, task) success rates.

Table I compares FA-RDP with the main baselines, Table II indicator-guided switching against the
high-frequency distilled sampler alone, Table III the high-frequency distillation variants. A table
is rendered with the methods that have trials; one with fewer than two such methods is left out
(except Table I, which always lists what exists). Columns follow the paper: Box, Button, Switch, Avg.
"""
from __future__ import annotations

from backend.results.schemas import SuccessRate
from fardp.eval.stats import wilson

TASK_COLUMNS = (("dual_box_flip", "Box"), ("dual_button_press", "Button"), ("dual_switch_toggle", "Switch"))

# Display names; a method missing here is shown by its registry name.
METHOD_LABELS = {
    "dp": "DP", "rdp": "RDP", "implicit_rdp": "ImplicitRDP", "regression": "Regression Policy w/ Force",
    "fardp": "FA-RDP (Ours)", "hf_alone": "High-frequency alone policy",
    "hf_distilled": "High-frequency distilled alone policy", "fardp-h": "High-frequency distilled alone policy",
    "meanflow": "MeanFlow Policy", "consistency": "Consistency Policy",
}

MAIN_BASELINES = ("dp", "rdp", "implicit_rdp", "regression")
DISTILLED_ALONE = ("hf_distilled", "fardp-h")  # two spellings of the same variant

TABLES = (
    ("I", "Main success rates", MAIN_BASELINES + ("fardp",)),
    ("II", "Indicator-guided switching comparison", DISTILLED_ALONE + ("fardp",)),
    ("III", "High-frequency distillation comparison", ("hf_alone", "meanflow", "consistency") + DISTILLED_ALONE),
)


def _cell(rate: SuccessRate | None) -> dict:
    if rate is None or rate.n == 0:
        return {"k": 0, "n": 0, "rate": None, "ci": None, "config_keys": [], "mixed_configs": False}
    # a cell that pools trials of more than one config is flagged, never shown as one result silently
    return {"k": rate.k, "n": rate.n, "rate": rate.rate, "ci": [rate.ci_low, rate.ci_high],
            "config_keys": rate.config_keys, "mixed_configs": len(rate.config_keys) > 1}


def _row(method: str, by_key: dict[tuple[str, str], SuccessRate], tasks: list[str]) -> dict:
    cells = {task: _cell(by_key.get((method, task))) for task in tasks}
    rates = [c["rate"] for c in cells.values() if c["rate"] is not None]
    k = sum(c["k"] for c in cells.values())
    n = sum(c["n"] for c in cells.values())
    lo, hi = wilson(k, n)
    # "Avg." as in the paper: the mean of the per-task rates; the pooled k/n and its interval beside it.
    return {"method": method, "label": METHOD_LABELS.get(method, method), "cells": cells,
            "average": sum(rates) / len(rates) if rates else None,
            "pooled": {"k": k, "n": n, "ci": [lo, hi] if n else None}}


def build_tables(rates: list[SuccessRate]) -> dict:
    """``{"tasks": [...], "tables": [{id, title, rows}], "lanes": [...]}`` for the methods present."""
    by_key = {(r.method, r.task): r for r in rates if r.n > 0}
    present = sorted({m for m, _ in by_key})
    known_tasks = [t for t, _ in TASK_COLUMNS]
    tasks = known_tasks + sorted({t for _, t in by_key} - set(known_tasks))
    labels = dict(TASK_COLUMNS)
    tables = []
    for table_id, title, methods in TABLES:
        rows = [m for m in methods if m in present]
        if table_id == "I":
            # every method with trials that no later table is about, so nothing present is hidden
            others = {m for _, _, ms in TABLES[1:] for m in ms}
            rows += [m for m in present if m not in rows and m not in others]
        elif len(rows) < 2:
            continue
        if rows:
            tables.append({"id": table_id, "title": title, "rows": [_row(m, by_key, tasks) for m in rows]})
    lanes = [{"method": r.method, "task": r.task, "n": r.n, "lanes": r.lanes} for r in rates if r.n > 0]
    return {"tasks": [{"name": t, "label": labels.get(t, t)} for t in tasks], "tables": tables, "lanes": lanes}


# One row per (table, method, task) of an export, plus the row's Avg. as task "avg" (the paper's column).
TABLE_EXPORT_COLUMNS = ("source", "table", "title", "method", "label", "task", "task_label", "k", "n", "rate",
                        "ci_low", "ci_high", "config_keys")


def table_rows(built: dict, source: str) -> list[dict]:
    """The tables of :func:`build_tables` as flat rows, in the order the page shows them."""
    labels = {t["name"]: t["label"] for t in built["tasks"]}
    rows = []
    for table in built["tables"]:
        for r in table["rows"]:
            common = {"source": source, "table": table["id"], "title": table["title"], "method": r["method"],
                      "label": r["label"]}
            for task, c in r["cells"].items():
                ci = c["ci"] or (None, None)
                rows.append({**common, "task": task, "task_label": labels.get(task, task), "k": c["k"], "n": c["n"],
                             "rate": c["rate"], "ci_low": ci[0], "ci_high": ci[1], "config_keys": c["config_keys"]})
            pooled = r["pooled"]
            ci = pooled["ci"] or (None, None)
            rows.append({**common, "task": "avg", "task_label": "Avg.", "k": pooled["k"], "n": pooled["n"],
                         "rate": r["average"], "ci_low": ci[0], "ci_high": ci[1]})
    return rows
