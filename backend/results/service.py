"""Success rates per (method, task) with Wilson intervals, pairwise Fisher tests, lane and failure
distributions. By default everything reads the effective columns, so the newest annotation overrides the
outcome the run reported (``verdict="judged"`` reads the run's own verdict instead); the work is one GROUP BY
query, whatever the number of trials."""
from __future__ import annotations

from collections import defaultdict
from itertools import combinations

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend.results.schemas import PairwiseTest, ResultsSummary, SuccessRate
from fardp.eval.stats import fisher_exact, wilson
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
    outcome, lane, failure = verdict_columns(verdict)
    outcome_counts = session.execute(_filtered(
        select(Trial.method, Trial.task, outcome, lane, failure, func.count())
        .group_by(Trial.method, Trial.task, outcome, lane, failure), **filters)).all()
    groups: dict[tuple[str, str], dict] = defaultdict(
        lambda: {"k": 0, "n": 0, "aborted": 0, "lanes": defaultdict(int), "failures": defaultdict(int)})
    total = 0
    for method, task, outcome, lane, failure, count in outcome_counts:
        g = groups[(method, task)]
        total += count
        if outcome == "aborted":
            g["aborted"] += count
            continue
        g["n"] += count
        g["k"] += count if outcome == "success" else 0
        g["lanes"][lane or "none"] += count
        if failure:
            g["failures"][failure] += count
    rates = []
    for (method, task), g in sorted(groups.items()):
        lo, hi = wilson(g["k"], g["n"])
        rates.append(SuccessRate(method=method, task=task, k=g["k"], n=g["n"],
                                 rate=g["k"] / g["n"] if g["n"] else None, ci_low=lo, ci_high=hi,
                                 aborted=g["aborted"], lanes=dict(g["lanes"]), failures=dict(g["failures"])))
    pairwise = []
    by_task: dict[str, list[SuccessRate]] = defaultdict(list)
    for r in rates:
        if r.n:
            by_task[r.task].append(r)
    for task, rs in sorted(by_task.items()):
        for a, b in combinations(rs, 2):
            pairwise.append(PairwiseTest(task=task, method_a=a.method, method_b=b.method,
                                         p_value=fisher_exact(a.k, a.n, b.k, b.n)))
    return ResultsSummary(rates=rates, pairwise=pairwise, trials=total)
