"""The re-test's tables, one vocabulary for every place that shows them: the rows of Tables I-III and the
ablations in the docs' order, the variant rows (a registered method under extra overrides), the row and task
labels (a method's from its spec in the registry, a variant's here), the text of a cell, and the verdict
report. ``benchmarks/results_report.py`` (docs/results.md's generated block), the lab's results tables, its
campaign page and ``fardp-lab campaign`` all read them here, so a row is labelled and ordered the same everywhere.

A row is a name: a registered method (``fardp``) or a variant (``fardp_eq3`` = ``fardp`` with the paper's Eq. 3
loss). A variant is its own row everywhere, never pooled with its base method.
"""
from __future__ import annotations

from collections.abc import Mapping

from fardp.vocabulary.tasks import TASK_LABELS

# the docs' column order (box, switch, button), with each task's column label
TASK_COLUMNS = dict(TASK_LABELS)
TASKS = list(TASK_COLUMNS)

# title -> rows, in the docs' order; the id is what the lab's API names a table by
TABLES = {
    "Table I. Main success rates": ["dp", "rdp", "implicit_rdp", "regression", "fardp"],
    "Table II. Indicator-guided switching": ["hf_distilled", "fardp"],
    "Table III. High-frequency distillation": ["hf_alone", "meanflow", "consistency", "hf_distilled"],
    "Ablations (force input; the paper's Eq. 3 loss)": ["implicit_rdp", "wrench_blind", "fardp", "fardp_eq3"],
}
TABLE_IDS = dict(zip(TABLES, ("I", "II", "III", "ablations")))

# rows that are a registered method under extra settings: (method, overrides). Each trains its own run.
VARIANTS = {"fardp_eq3": ("fardp", ["model.diffusion.loss_weighting=eps"])}  # Eq. 3 as written (no Min-SNR)

# a variant's labels: (table, sentence); a method's are its spec's (fardp.policies.registry: label, short_label)
VARIANT_LABELS = {"fardp_eq3": ("FA-RDP, Eq. 3 loss (no Min-SNR)", "FA-RDP (Eq. 3 loss)")}


class _Labels(Mapping):
    """Row -> its table label, for every row of the tables (any other name: :func:`label`)."""

    def __getitem__(self, row: str) -> str:
        return label(row)

    def __iter__(self):
        return iter(all_rows())

    def __len__(self) -> int:
        return len(all_rows())


LABELS = _Labels()


def all_rows() -> list[str]:
    """Every row of the tables, in their order (a row in two tables once)."""
    return list(dict.fromkeys(m for ms in TABLES.values() for m in ms))


def base_method(row: str) -> str:
    """The registered method a row runs (a variant names its method in :data:`VARIANTS`)."""
    return VARIANTS[row][0] if row in VARIANTS else row


def variant_overrides(row: str) -> list[str]:
    return list(VARIANTS[row][1]) if row in VARIANTS else []


def label(row: str) -> str:
    """How a table names a row: a variant's own label, else its method's (the registry's), else the name."""
    from fardp.policies.registry import label as method_label

    return VARIANT_LABELS[row][0] if row in VARIANT_LABELS else method_label(row)


def short_label(row: str) -> str:
    """How a sentence (a verdict) names a row."""
    from fardp.policies.registry import short_label as method_short_label

    return VARIANT_LABELS[row][1] if row in VARIANT_LABELS else method_short_label(row)


def vocabulary() -> dict:
    """The methods, the variants and the tables as plain data (what the lab's meta endpoint serves)."""
    from fardp.policies import registry

    methods = {name: {"label": registry.label(name), "short_label": registry.short_label(name),
                      "summary": registry.get_spec(name).summary} for name in registry.method_names()}
    variants = {row: {"method": method, "overrides": list(overrides), "label": label(row),
                      "short_label": short_label(row)} for row, (method, overrides) in VARIANTS.items()}
    tables = [{"id": TABLE_IDS[title], "title": title, "rows": list(rows)} for title, rows in TABLES.items()]
    return {"methods": methods, "variants": variants, "tables": tables}


def task_label(task: str) -> str:
    return TASK_COLUMNS.get(task, task)


def ordered_tasks(tasks) -> list[str]:
    """The tasks in the docs' column order, any other task after them (sorted)."""
    tasks = set(tasks)
    return [t for t in TASKS if t in tasks] + sorted(tasks - set(TASKS))


def cell_text(k: int, n: int) -> str:
    """A cell as the docs write it: ``k/n (lo–hi%)`` with the Wilson 95% interval."""
    from fardp.eval.stats import wilson

    lo, hi = wilson(k, n)
    return f"{k}/{n} ({100 * lo:.0f}–{100 * hi:.0f}%)"


def verdict_report(cells: dict, margin: float | None = None) -> str:
    """The verdict of every claim of the paper (and the ablations) from (row, task) -> ``verdicts.Cell``: the
    text of docs/results.md's block and of the lab's campaign verdicts (``fardp-lab campaign verdicts``).
    ``margin``: the equivalence margin a campaign spec declared before its run (None: none declared)."""
    from fardp.eval.verdicts import verdicts

    paired = any(c.rows is not None for c in cells.values())
    lines = ["", "Verdicts (alpha 0.05; success pooled over tasks by Cochran-Mantel-Haenszel, McNemar per task on "
             "shared seeds" + ("" if paired else "; paired tests unavailable: this file keeps k/n only")
             + ("" if margin is None else f"; equivalence by TOST at the declared +-{100 * margin:.0f} points") + ")"]
    lines += [v.line() for v in verdicts(cells, margin=margin)]
    return "\n".join(lines)
