"""Success rates per (method, task) with Wilson intervals, pairwise Fisher tests, lane and failure
distributions. By default everything reads the effective columns, so the newest annotation overrides the
outcome the run reported (``verdict="judged"`` reads the run's own verdict instead); the work is one GROUP BY
query, whatever the number of trials."""
from __future__ import annotations

from collections import defaultdict
from itertools import combinations

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend.errors import AppError
from backend.results.schemas import PairwiseTest, ResultGroup, ResultGroups, ResultsSummary, SuccessRate
from backend.results.tally import Tally
from fardp.eval.stats import fisher_exact
from backend.trials.models import Trial


def _filtered(stmt, experiment_id=None, source=None, since=None, until=None, annotated_only=False,
              task=None, method=None, job_id=None):
    for col, val in ((Trial.experiment_id, experiment_id), (Trial.source, source), (Trial.task, task),
                     (Trial.method, method), (Trial.job_id, job_id)):
        if val is not None:
            stmt = stmt.where(col == val)
    if since is not None:
        stmt = stmt.where(Trial.created_at >= since)
    if until is not None:
        stmt = stmt.where(Trial.created_at < until)
    if annotated_only:
        stmt = stmt.where(Trial.annotation_count > 0)
    return stmt


VERDICTS = ("annotated", "judged")


def verdict_columns(verdict: str = "annotated"):
    """(outcome, lane, failure category) columns of a verdict: ``annotated``, what counts now (the newest
    annotation, else what the run reported); ``judged``, what the simulator or the robot's runtime reported
    itself, whatever people annotated since."""
    if verdict == "judged":
        return Trial.outcome, Trial.lane, Trial.failure_category
    if verdict == "annotated":
        return Trial.eff_outcome, Trial.eff_lane, Trial.eff_failure_category
    raise ValueError(f"verdict: {verdict!r} is not one of {', '.join(VERDICTS)}")


def summary(session: Session, verdict: str = "annotated", **filters) -> ResultsSummary:
    """Success per (row, task): a variant is its own row, with the config keys and training seeds it pools."""
    outcome_col, lane_col, failure_col = verdict_columns(verdict)
    row_col = func.coalesce(Trial.row, Trial.method)
    outcome_counts = session.execute(_filtered(
        select(row_col, Trial.method, Trial.task, outcome_col, lane_col, failure_col, Trial.config_key,
               Trial.train_seed, func.count())
        .group_by(row_col, Trial.method, Trial.task, outcome_col, lane_col, failure_col, Trial.config_key,
                  Trial.train_seed), **filters)).all()
    groups: dict[tuple[str, str], dict] = defaultdict(
        lambda: {"tally": Tally(), "lanes": defaultdict(int), "failures": defaultdict(int), "keys": set(),
                 "seeds": set(), "methods": set()})
    total = 0
    for row, method, task, outcome, lane, failure, key, train_seed, count in outcome_counts:
        g = groups[(row, task)]
        g["keys"].add(key)
        g["seeds"].add(train_seed)
        g["methods"].add(method)
        total += count
        if not g["tally"].add(outcome, count):
            continue
        g["lanes"][lane or "none"] += count
        if failure:
            g["failures"][failure] += count
    rates = [SuccessRate(row=row, method=sorted(g["methods"])[0], task=task, **g["tally"].fields(),
                         lanes=dict(g["lanes"]), failures=dict(g["failures"]),
                         config_keys=sorted(g["keys"], key=lambda k: k or ""),
                         train_seeds=sorted(g["seeds"], key=lambda x: (x is None, x or 0)))
             for (row, task), g in sorted(groups.items())]
    pairwise = []
    by_task: dict[str, list[SuccessRate]] = defaultdict(list)
    for r in rates:
        if r.n:
            by_task[r.task].append(r)
    for task, rs in sorted(by_task.items()):
        for a, b in combinations(rs, 2):
            pairwise.append(PairwiseTest(task=task, row_a=a.row, row_b=b.row,
                                         p_value=fisher_exact(a.k, a.n, b.k, b.n)))
    return ResultsSummary(rates=rates, pairwise=pairwise, trials=total)


# What results can be grouped by (the API's names), and the column each one reads.
GROUP_KEYS = {"row": func.coalesce(Trial.row, Trial.method), "method": Trial.method, "task": Trial.task,
              "experiment": Trial.experiment_id, "config_key": Trial.config_key, "train_seed": Trial.train_seed,
              "source": Trial.source, "tau": Trial.tau}


def parse_group_by(text: str) -> list[str]:
    keys = [k.strip() for k in text.split(",") if k.strip()]
    bad = [k for k in keys if k not in GROUP_KEYS]
    if bad or not keys:
        raise AppError(f"group_by: {', '.join(map(repr, bad)) or 'nothing'} is not a comma-separated choice of "
                       f"{', '.join(GROUP_KEYS)}", 422, "group_by")
    return list(dict.fromkeys(keys))


def grouped(session: Session, group_by: list[str], verdict: str = "annotated", **filters) -> ResultGroups:
    """Success k/n per combination of the ``group_by`` keys, each cell with the config keys it pools: one
    GROUP BY over the chosen columns, the config key and the outcome. Without a source filter, source is
    always one of the keys (sim and real are never pooled)."""
    if filters.get("source") is None and "source" not in group_by:
        group_by = [*group_by, "source"]
    cols = [GROUP_KEYS[k] for k in group_by]
    outcome_col = verdict_columns(verdict)[0]
    counts = session.execute(_filtered(
        select(*cols, Trial.config_key, Trial.train_seed, outcome_col, func.count())
        .group_by(*cols, Trial.config_key, Trial.train_seed, outcome_col), **filters)).all()
    cells: dict[tuple, dict] = defaultdict(lambda: {"tally": Tally(), "keys": defaultdict(int),
                                                    "seeds": defaultdict(int)})
    total = 0
    for *values, key, train_seed, outcome, count in counts:
        c = cells[tuple(values[:len(cols)])]
        total += count
        c["keys"][key or ""] += count
        c["seeds"]["" if train_seed is None else str(train_seed)] += count
        c["tally"].add(outcome, count)
    rows = []
    # nulls last within each key; each position holds one column's type, so the pairs always compare
    for values, c in sorted(cells.items(), key=lambda kv: tuple((v is None, 0 if v is None else v) for v in kv[0])):
        rows.append(ResultGroup(group=dict(zip(group_by, values)), **c["tally"].fields(), config_keys=dict(c["keys"]),
                                mixed_configs=len(c["keys"]) > 1, train_seeds=dict(c["seeds"]),
                                mixed_train_seeds=len(c["seeds"]) > 1))
    return ResultGroups(group_by=group_by, rows=rows, trials=total)
