"""The verdict of each paper claim on the lab's trials, by the project's one statistics module
(:mod:`fardp.eval.verdicts`, reported by :func:`fardp.eval.tables.verdict_report`, the text docs/results.md's
generated block holds): the trials of each (row, task) become one cell with its per-trial rows (seed, success,
lane, σ around contact, training seed), exactly what a cell's JSONL gives the report. A variant is its own row; a
cell that pools several trained networks (training seeds) is named in ``replicates``, and its claims are judged
stratified by task x training seed (a trial with no training seed is training seed 0)."""
from __future__ import annotations

from collections import defaultdict

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend.results.service import _filtered, verdict_columns
from backend.trials.models import Trial
from fardp.records import LANES
from fardp.eval.tables import verdict_report
from fardp.eval.verdicts import Cell, verdicts

# the per-trial summaries a claim reads (the sigma claim), kept in a trial's info by the import and the eval stage
SIGMA_FIELDS = ("sigma_pre_contact_mean", "sigma_in_contact_mean")


def cells(session: Session, verdict: str = "annotated", train_seed: int | None = None,
          seed_range: tuple[int, int] | None = None, **filters) -> tuple[dict[tuple[str, str], Cell], dict[tuple[str, str], list]]:
    """((row, task) -> Cell, (row, task) -> the training seeds it pools, where several)."""
    outcome_col, lane_col, _ = verdict_columns(verdict)
    stmt = select(func.coalesce(Trial.row, Trial.method), Trial.task, Trial.seed, outcome_col, lane_col,
                  Trial.train_seed, Trial.info).order_by(Trial.id)
    if train_seed is not None:
        stmt = stmt.where(Trial.train_seed == train_seed)
    if seed_range is not None:  # one seed block (a campaign's final or confirmation block)
        stmt = stmt.where(Trial.seed >= seed_range[0], Trial.seed < seed_range[1])
    rows: dict[tuple[str, str], list[dict]] = defaultdict(list)
    seeds: dict[tuple[str, str], set] = defaultdict(set)
    for row, task, seed, outcome, lane, tseed, info in session.execute(_filtered(stmt, **filters)):
        if outcome == "aborted":
            continue
        seeds[(row, task)].add(tseed)
        line = {"seed": seed, "success": outcome == "success", "lane": lane, "train_seed": tseed}
        line.update({k: (info or {}).get(k) for k in SIGMA_FIELDS})
        rows[(row, task)].append(line)
    out = {}
    for key, lines in rows.items():
        lanes = {lane: sum(r["lane"] == lane for r in lines) for lane in LANES}
        out[key] = Cell(k=sum(r["success"] for r in lines), n=len(lines), lanes=lanes,
                        rows=[r for r in lines if r["seed"] is not None])
    mixed = {key: sorted(s, key=lambda x: (x is None, x or 0)) for key, s in seeds.items() if len(s) > 1}
    return out, mixed


def report(session: Session, margin: float | None = None, **filters) -> dict:
    """The verdicts of every claim (structured and as the report's text) on the filtered trials; ``margin`` is
    the equivalence margin declared before the run (a campaign spec's), None where none was."""
    by_cell, mixed = cells(session, **filters)
    judged = verdicts(by_cell, margin=margin)
    return {"text": verdict_report(by_cell, margin=margin).strip("\n"),
            "verdicts": [{"claim": v.claim.name, "kind": v.claim.kind, "a": v.claim.a, "b": v.claim.b,
                          "verdict": v.verdict, "effect": v.effect, "detail": v.detail, "n_needed": v.n_needed,
                          "margin": v.margin, "n_needed_equivalence": v.n_needed_equivalence,
                          "difference": v.difference, "ci": v.ci, "seed_difference": v.seed_difference,
                          "seed_ci": v.seed_ci,
                          "text": v.line()} for v in judged],
            "replicates": [{"row": r, "task": t, "train_seeds": s} for (r, t), s in sorted(mixed.items())]}
