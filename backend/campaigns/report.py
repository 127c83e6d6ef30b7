"""What a campaign shows: the live state of every cell, its tables (k/n with Wilson 95% per row, task, training
seed and block, rows in the docs' order), the verdicts of the paper's claims per block (the one statistics
module, ``backend.results.verdicts`` over ``fardp.eval.verdicts``) and every per-trial row. The trials are those of
the campaign's experiment (its eval jobs, or the cells an import brought), never its τ calibration runs."""
from __future__ import annotations

from collections import defaultdict

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend.campaigns.models import Campaign
from backend.campaigns.service import demos_mismatch, in_scope, nodes, spec_of
from backend.db import utcnow
from backend.jobs.models import STAGE_DONE, Job
from backend.results import verdicts as claim_verdicts
from backend.trials.models import Trial
from fardp.eval import tables as vocabulary
from fardp.eval.stats import wilson
from fardp.seeds import BLOCKS, block_of

TRIAL_COLUMNS = ("row", "method", "task", "train_seed", "block", "seed", "success", "outcome", "failure_category",
                 "lane", "duration_s", "tau", "config_key", "job_id", "uid")


def _rows_order(spec, present) -> list[str]:
    """The docs' table order first, then the spec's other rows."""
    order = [r for r in vocabulary.all_rows() if r in present] + [r for r in spec.rows if r not in vocabulary.all_rows()]
    return order + sorted(set(present) - set(order))


def cells(session: Session, camp: Campaign) -> list[dict]:
    """One object per (row, task, training seed, block) with trials: k, n, rate, Wilson 95%."""
    spec = spec_of(camp)
    counts = session.execute(
        select(func.coalesce(Trial.row, Trial.method), Trial.task, Trial.train_seed, Trial.seed, Trial.eff_outcome)
        .where(Trial.experiment_id == camp.experiment_id)).all()
    tally: dict[tuple, list[int]] = defaultdict(lambda: [0, 0])
    for row, task, tseed, seed, outcome in counts:
        if outcome == "aborted":
            continue
        key = (row, task, tseed, block_of(seed) if seed is not None else None)
        tally[key][1] += 1
        tally[key][0] += outcome == "success"
    rows = _rows_order(spec, {k[0] for k in tally})
    tasks = vocabulary.ordered_tasks({k[1] for k in tally} | set(spec.tasks))
    out = []
    for key in sorted(tally, key=lambda k: (rows.index(k[0]), tasks.index(k[1]), k[2] if k[2] is not None else -1,
                                           k[3] or "")):
        k, n = tally[key]
        lo, hi = wilson(k, n)
        row, task, tseed, block = key
        out.append({"row": row, "label": spec.label(row) if row in spec.rows else vocabulary.label(row),
                    "task": task, "task_label": vocabulary.task_label(task), "train_seed": tseed, "block": block,
                    "k": k, "n": n, "rate": k / n if n else None, "ci_low": lo, "ci_high": hi})
    return out


def tables(session: Session, camp: Campaign) -> dict:
    """Tables I-III and the ablations per block: each row's cells per task (pooled over its training seeds, the
    seeds listed), in the docs' order, with the rows of the spec that no table names under "Other rows"."""
    spec = spec_of(camp)
    by = defaultdict(lambda: [0, 0, set()])
    for c in cells(session, camp):
        b = by[(c["block"], c["row"], c["task"])]
        b[0] += c["k"]
        b[1] += c["n"]
        b[2].add(c["train_seed"])
    blocks = [b for b in spec.blocks] + sorted({k[0] for k in by if k[0] not in spec.blocks and k[0]})
    tasks = vocabulary.ordered_tasks(spec.tasks)
    out = []
    for block in blocks:
        present = {r for (b, r, _) in by if b == block}
        groups = [(vocabulary.TABLE_IDS[t], t, [r for r in rows if r in present]) for t, rows in vocabulary.TABLES.items()]
        others = [r for r in _rows_order(spec, present) if r not in vocabulary.all_rows() and r in present]
        if others:
            groups.append(("other", "Other rows", others))
        for table_id, title, rows in groups:
            if not rows:
                continue
            table = {"block": block, "id": table_id, "title": title, "rows": []}
            for r in rows:
                row_cells = {}
                for t in tasks:
                    k, n, seeds = by.get((block, r, t), (0, 0, set()))
                    lo, hi = wilson(k, n)
                    row_cells[t] = {"k": k, "n": n, "rate": k / n if n else None, "ci": [lo, hi] if n else None,
                                    "text": vocabulary.cell_text(k, n) if n else "–",
                                    "train_seeds": sorted(s for s in seeds if s is not None)}
                table["rows"].append({"row": r, "label": spec.label(r) if r in spec.rows else vocabulary.label(r),
                                      "cells": row_cells})
            out.append(table)
    return {"campaign": camp.name, "tasks": [{"name": t, "label": vocabulary.task_label(t)} for t in tasks],
            "tables": out}


def verdicts(session: Session, camp: Campaign) -> list[dict]:
    """The claims' verdicts on each block of the campaign, equivalence judged at the spec's declared margin."""
    spec = spec_of(camp)
    out = []
    for name in spec.blocks:
        block = BLOCKS[name]
        out.append({"block": name, **claim_verdicts.report(session, experiment_id=camp.experiment_id, source="sim",
                                                           seed_range=(block.start, block.stop),
                                                           margin=spec.equivalence_margin)})
    return out


def status(session: Session, camp: Campaign) -> dict:
    """Every cell's state: waiting (for what), queued, training (its stage and step), evaluating k of n, done."""
    spec = spec_of(camp)
    have = nodes(session, camp)
    jobs = {n.key: session.get(Job, n.job_id) for n in have.values() if n.job_id is not None}
    done_trials = dict(session.execute(select(Trial.job_id, func.count()).where(
        Trial.job_id.in_([j.id for j in jobs.values()] or [-1])).group_by(Trial.job_id)).all())
    stored = {(c["row"], c["task"], c["train_seed"], c["block"]): c["n"] for c in cells(session, camp)}
    out = []
    for cell in spec.cells():
        want = spec.blocks[cell.block].trials
        evals = [k for k in have if k.startswith(f"eval/{cell.row}/{cell.task}/{cell.train_seed}/{cell.block}/")]
        ran = sum(done_trials.get(jobs[k].id, 0) for k in evals if k in jobs)
        state, detail = "waiting", ""
        if not evals and stored.get((cell.row, cell.task, cell.train_seed, cell.block), 0) >= want:
            state, ran = "done", stored[(cell.row, cell.task, cell.train_seed, cell.block)]  # imported cells
        elif evals:
            states = [jobs[k].status for k in evals if k in jobs]
            if all(s == "succeeded" for s in states) and ran >= want:
                state = "done"
            elif any(s == "running" for s in states):
                state, detail = "evaluating", f"{ran} of {want}"
            elif any(s in ("failed", "lost", "cancelled") for s in states):
                state = next(s for s in states if s in ("failed", "lost", "cancelled"))
            else:
                state = "queued"
        else:
            state, detail = _blocker(spec, have, jobs, cell)
            if state == "waiting" and not in_scope(camp, cell.row, cell.task, cell.train_seed):
                detail = "not in the scope of the last submission"
        out.append({"row": cell.row, "task": cell.task, "train_seed": cell.train_seed, "block": cell.block,
                    "state": state, "detail": detail, "trials": ran, "of": want})
    counts: dict[str, int] = defaultdict(int)
    for c in out:
        counts[c["state"]] += 1
    return {"campaign": camp.name, "id": camp.id, "status": camp.status, "experiment_id": camp.experiment_id,
            "scope": camp.scope, "cells": out, "counts": dict(counts), "jobs": len(jobs)}


def _blocker(spec, have, jobs, cell) -> tuple[str, str]:
    """(state, what an evaluation waits for): the task's demos, its training (stage and step), its distillation,
    its τ; a source that failed, was lost or cancelled is the cell's state."""
    owner = spec.owner(cell.row)
    for key, what in ((f"demos/{cell.task}", "demos"), (f"train/{owner}/{cell.task}/{cell.train_seed}", "training"),
                      (f"distil/{cell.row}/{cell.task}/{cell.train_seed}", "training")):
        job = jobs.get(key)
        if key.startswith("distil/") and key not in have:
            continue
        if job is None:
            return "waiting", f"{what}: not started"
        if what == "demos" and job.status == "succeeded" and (why := demos_mismatch(spec, cell.task, job)):
            return "failed", why
        if job.status != "succeeded":
            step = (job.metrics or {}).get("step")
            where = f"{job.current_stage or ''} step {step}" if step is not None else (job.current_stage or "")
            if job.status == "running":
                where += stage_pace(job)
            state = job.status if job.status in ("failed", "lost", "cancelled") else (
                "training" if what == "training" and job.status == "running" else "waiting")
            return state, f"{what}: {job.status} {where} (job {job.id})".replace("  ", " ")
    cal = [k for k in have if k.startswith(f"calibrate/{cell.row}/{cell.task}/{cell.train_seed}/")]
    if cal:
        left = [k for k in cal if jobs.get(k) is None or jobs[k].status != "succeeded"]
        bad = [jobs[k].status for k in left if jobs.get(k) is not None and jobs[k].status in ("failed", "lost",
                                                                                              "cancelled")]
        if bad:
            return bad[0], "calibrating τ"
        if left:
            return "waiting", f"calibrating τ: {len(cal) - len(left)} of {len(cal)} thresholds done"
    return "waiting", "next pass"


def stage_pace(job: Job) -> str:
    """", 25% of stage1, about 30 min left in it, then stage2, stage3": the running stage's share done and its
    time left at its pace since it started, and the stages still to come (whose pace nothing has measured yet); ""
    before it has measured any progress. A stage resumed from a checkpoint counts from its restart, so its first
    estimates are short."""
    stage = next((st for st in job.stages if st.status == "running"), None)
    if stage is None or stage.started_at is None or (stage.progress or 0.0) <= 0.0:
        return ""
    done = min(1.0, stage.progress)
    elapsed = (utcnow() - stage.started_at).total_seconds()
    left_min = max(0.0, elapsed * (1.0 - done) / done) / 60.0
    left = (f"{left_min:.0f} min" if left_min < 90 else f"{left_min / 60:.1f} h")
    after = [st.name for st in job.stages[job.stages.index(stage) + 1:] if st.status not in STAGE_DONE]
    return f", {100 * done:.0f}% of {stage.name}, about {left} left in it" + (f", then {', '.join(after)}" if after else "")


def trial_rows(session: Session, camp: Campaign):
    """Every per-trial row of the campaign (its cells' trials), in id order, for the download."""
    stmt = (select(func.coalesce(Trial.row, Trial.method), Trial.method, Trial.task, Trial.train_seed, Trial.seed,
                   Trial.eff_outcome, Trial.eff_failure_category, Trial.eff_lane, Trial.duration_s, Trial.tau,
                   Trial.config_key, Trial.job_id, Trial.uid)
            .where(Trial.experiment_id == camp.experiment_id).order_by(Trial.id))
    for row, method, task, tseed, seed, outcome, failure, lane, dur, tau, key, job_id, uid in session.execute(stmt):
        yield {"row": row, "method": method, "task": task, "train_seed": tseed,
               "block": block_of(seed) if seed is not None else None, "seed": seed, "success": outcome == "success",
               "outcome": outcome, "failure_category": failure, "lane": lane, "duration_s": dur, "tau": tau,
               "config_key": key, "job_id": job_id, "uid": uid}
