"""The compare view's data for two or more jobs or experiments: the diff of their resolved configs, their loss
curves by stage, success per task side by side with Fisher's exact test (McNemar's on the seeds both ran), lane
coverage, and the seeds several of them ran (for overlaying two trials' traces). The tests are
``fardp.eval.stats``'s, the ones the benchmark tables use."""
from __future__ import annotations

import math
from collections import defaultdict
from itertools import combinations

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend.compare.schemas import (Cell, CompareOut, ConfigDifference, Group, LaneCount, LossCurve, McNemar,
                                     PairedSeed, PairTest, Side, SuccessRow)
from backend.errors import AppError
from backend.experiments.models import Experiment
from backend.results.tally import Tally
from backend.jobs.models import Job
from backend.trials.models import Trial
from fardp.eval.stats import fisher_exact, mcnemar_paired

MAX_SIDES = 10
MAX_TRIALS_PER_SIDE = 20_000
MAX_PAIRED_SEEDS = 500


def parse_ids(text: str, field: str) -> list[int]:
    try:
        ids = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise AppError(f"{field}: {text!r} is not a comma-separated list of ids", 422, field) from None
    if any(i < 0 or i > 2**31 - 1 for i in ids):
        raise AppError(f"{field}: ids are between 0 and {2**31 - 1}", 422, field)
    return list(dict.fromkeys(ids))


def flatten(tree, prefix: str = "") -> dict:
    if not isinstance(tree, dict):
        return {prefix.rstrip("."): tree} if prefix else {}
    out = {}
    for k, v in tree.items():
        out.update(flatten(v, f"{prefix}{k}.") if isinstance(v, dict) and v else {f"{prefix}{k}": v})
    return out


def config_diff(configs: list[dict]) -> tuple[list[ConfigDifference], int]:
    flat = [flatten(c) for c in configs]
    keys = sorted(set().union(*flat))
    missing = object()
    diffs, same = [], 0
    for key in keys:
        values = [f.get(key, missing) for f in flat]
        if all(v is not missing for v in values) and all(v == values[0] for v in values):
            same += 1
        else:
            diffs.append(ConfigDifference(key=key, values=[None if v is missing else v for v in values]))
    return diffs, same


def loss_curves(side: int, history: list[dict]) -> list[LossCurve]:
    """One curve per (stage, loss key), on the stage's own step (stages restart their step count)."""
    curves: dict[tuple[str, str], LossCurve] = {}
    for i, m in enumerate(history or []):
        for key, v in m.items():
            if not key.startswith("loss") or not isinstance(v, (int, float)) or isinstance(v, bool) \
                    or not math.isfinite(v):  # a diverged step has no point (JSON has no NaN)
                continue
            stage = str(m.get("stage") or "?")
            c = curves.setdefault((stage, key), LossCurve(side=side, stage=stage, key=key, x=[], y=[]))
            step = m.get("step", i)
            c.x.append(float(step) if isinstance(step, (int, float)) and math.isfinite(step) else float(i))
            c.y.append(float(v))
    return list(curves.values())


def _trials(session: Session, where) -> list:
    return session.execute(select(Trial.id, Trial.task, Trial.method, func.coalesce(Trial.row, Trial.method)
                                  .label("row"), Trial.config_key, Trial.train_seed, Trial.seed, Trial.eff_outcome,
                                  Trial.eff_lane, Trial.job_id).where(where).order_by(Trial.id)
                           .limit(MAX_TRIALS_PER_SIDE)).all()


def _split(trials) -> list[tuple[tuple, list]]:
    """A side's trials per (row, config key, training seed), in that order: one group is one row run by one
    trained network under one config per task, so a seed appears in it once per task and McNemar pairs the right
    trials. A row whose tasks each have one config (per-task overrides give each task its own) is one group, its
    config key None; a row with two configs on one task is split by config key."""
    by: dict[tuple, list] = defaultdict(list)
    for t in trials:
        by[(t.row, t.train_seed)].append(t)
    out = []
    for (row, tseed), group in by.items():
        keys_per_task: dict[str, set] = defaultdict(set)
        for t in group:
            keys_per_task[t.task].add(t.config_key)
        if all(len(k) == 1 for k in keys_per_task.values()):
            keys = {k for ks in keys_per_task.values() for k in ks}
            out.append(((row, keys.pop() if len(keys) == 1 else None, tseed), group))
            continue
        per_key: dict[str | None, list] = defaultdict(list)
        for t in group:
            per_key[t.config_key].append(t)
        out += [((row, key, tseed), ts) for key, ts in per_key.items()]
    return sorted(out, key=lambda kv: tuple((v is None, v if v is not None else 0) for v in kv[0]))


def _suffix(key: tuple, keys: list[tuple]) -> str:
    """What tells a group apart from the side's other groups of its row: its config key and training seed,
    shown only where the row has several."""
    row, ckey, tseed = key
    same_row = [k for k in keys if k[0] == row]
    out = ""
    if len({k[1] for k in same_row}) > 1:
        out += f" · config {ckey or '?'}"
    if len({k[2] for k in same_row}) > 1:
        out += f" · train seed {tseed if tseed is not None else '?'}"
    return out


# The diff's rows that are no config key: what a side is (method, task) and the τ its trials ran with, which
# its config may not hold (runtime.tau unset: Stage 2's or a calibration's τ ran, as each trial records it).
TAU_RAN = "τ that ran (trials)"


def _tau_ran(session: Session, where):
    taus = sorted(t for t in session.scalars(select(Trial.tau).where(where).distinct()) if t is not None)
    return None if not taus else taus[0] if len(taus) == 1 else taus


def _sides(session: Session, job_ids: list[int], experiment_ids: list[int]):
    """(Side, config, loss history, [(Group, trials)]) per side."""
    out = []
    for job_id in job_ids:
        job = session.get(Job, job_id)
        if job is None:
            raise AppError(f"jobs: job {job_id} does not exist", 422, "jobs")
        side = len(out)
        label = f"job {job.id} · {job.method} · {job.task}"
        split = _split(_trials(session, Trial.job_id == job.id)) or [((job.method, job.config_key, None), [])]
        keys = [k for k, _ in split]
        groups = [(Group(side=side, label=label + ("" if k[0] == job.method else f" · {k[0]}") + _suffix(k, keys),
                         method=job.method, row=k[0], config_key=k[1], train_seed=k[2]), trials)
                  for k, trials in split]
        config = {"method": job.method, "task": job.task, TAU_RAN: _tau_ran(session, Trial.job_id == job.id),
                  **(job.config or {})}
        reused = [st.name for st in sorted(job.stages, key=lambda st: st.position) if st.status == "reused"]
        out.append((Side(kind="job", id=job.id, label=label, reused=reused, from_job=job.from_job_id if reused else None),
                    config, job.metrics_history or [], groups))
    for exp_id in experiment_ids:
        exp = session.get(Experiment, exp_id)
        if exp is None:
            raise AppError(f"experiments: experiment {exp_id} does not exist", 422, "experiments")
        side = len(out)
        cell_of = {job_id: (cell or {}).get("override_set") for job_id, cell in session.execute(
            select(Job.id, Job.grid_cell).where(Job.experiment_id == exp.id))}
        by_set: dict[int | None, list] = defaultdict(list)
        for t in _trials(session, Trial.experiment_id == exp.id):
            by_set[cell_of.get(t.job_id)].append(t)
        groups = []
        for oset, set_trials in sorted(by_set.items(), key=lambda kv: (kv[0] is None, kv[0] or 0)):
            split = _split(set_trials)
            keys = [k for k, _ in split]
            for k, trials in split:
                label = f"{exp.name} · {k[0]}" + (f" · set #{oset + 1}" if oset is not None else "") + _suffix(k, keys)
                groups.append((Group(side=side, label=label, method=trials[0].method, row=k[0], config_key=k[1],
                                     train_seed=k[2], override_set=oset), trials))
        groups.sort(key=lambda g: (g[0].row or "", g[0].override_set is None, g[0].override_set or 0))
        out.append((Side(kind="experiment", id=exp.id, label=exp.name),
                    {TAU_RAN: _tau_ran(session, Trial.experiment_id == exp.id), **(exp.grid or {})}, [], groups))
    return out


def _cell(trials) -> Cell:
    tally = Tally()
    for t in trials:
        tally.add(t.eff_outcome)
    return Cell(**tally.fields())


def compare(session: Session, job_ids: list[int], experiment_ids: list[int]) -> CompareOut:
    if len(job_ids) + len(experiment_ids) < 2 and not experiment_ids:
        raise AppError("jobs: name two or more jobs or experiments to compare (jobs=3,7 or experiments=1,2), or "
                       "one experiment (its rows side by side)", 422, "jobs")
    if len(job_ids) + len(experiment_ids) > MAX_SIDES:
        raise AppError(f"jobs: at most {MAX_SIDES} jobs and experiments in one comparison", 422, "jobs")
    sides = _sides(session, job_ids, experiment_ids)
    diffs, same = config_diff([config for _, config, _, _ in sides])
    losses = [c for i, (_, _, history, _) in enumerate(sides) for c in loss_curves(i, history)]
    groups = [(g, trials) for _, _, _, gs in sides for g, trials in gs]
    by_task = [defaultdict(list) for _ in groups]
    for i, (_, trials) in enumerate(groups):
        for t in trials:
            by_task[i][t.task].append(t)
    tasks = sorted(set().union(*by_task)) if groups else []
    success = [SuccessRow(task=task, cells=[_cell(b.get(task, [])) for b in by_task]) for task in tasks]
    tests, lanes, paired = [], [], []
    for task, row in zip(tasks, success):
        outcomes = [{t.seed: t.eff_outcome == "success" for t in b.get(task, [])
                     if t.seed is not None and t.eff_outcome != "aborted"} for b in by_task]
        for a, b in combinations(range(len(groups)), 2):
            ca, cb = row.cells[a], row.cells[b]
            if not ca.n or not cb.n:
                continue
            pair = mcnemar_paired(outcomes[a], outcomes[b])
            tests.append(PairTest(task=task, a=a, b=b, fisher_p=fisher_exact(ca.k, ca.n, cb.k, cb.n),
                                  mcnemar=None if pair is None else McNemar(n=pair.n, both=pair.both, only_a=pair.b,
                                                                             only_b=pair.c, p_value=pair.pvalue)))
        for i, b in enumerate(by_task):
            ended = [t for t in b.get(task, []) if t.eff_outcome != "aborted"]
            if ended:
                counts: dict[str, int] = defaultdict(int)
                for t in ended:
                    counts[t.eff_lane or "none"] += 1
                lanes.append(LaneCount(group=i, task=task, n=len(ended), lanes=dict(counts)))
        ids_by_seed: dict[int, list[int | None]] = defaultdict(lambda: [None] * len(groups))
        for i, b in enumerate(by_task):
            for t in b.get(task, []):
                if t.seed is not None:
                    ids_by_seed[t.seed][i] = t.id
        for seed in sorted(ids_by_seed):
            ids = ids_by_seed[seed]
            if sum(x is not None for x in ids) >= 2 and len(paired) < MAX_PAIRED_SEEDS:
                paired.append(PairedSeed(task=task, seed=seed, trials=ids))
    return CompareOut(sides=[s for s, _, _, _ in sides], groups=[g for g, _ in groups], config_diff=diffs,
                      config_same=same, losses=losses, success=success, tests=tests, lanes=lanes,
                      paired_seeds=paired)


COMPARE_TABLES = ("success", "tests", "config")


def export_rows(out: CompareOut, table: str) -> tuple[list[dict], list[str]]:
    """One of the compare view's tables as rows + columns for :mod:`backend.export`: ``success`` (a row per
    task and group), ``tests`` (a row per task and pair of groups) or ``config`` (a row per differing key)."""
    labels = [g.label for g in out.groups]
    if table == "success":
        rows = [{"task": r.task, "group": i, "label": labels[i], "row": out.groups[i].row,
                 "method": out.groups[i].method, "config_key": out.groups[i].config_key,
                 "train_seed": out.groups[i].train_seed, **c.model_dump()}
                for r in out.success for i, c in enumerate(r.cells)]
        return rows, ["task", "group", "label", "row", "method", "config_key", "train_seed", "k", "n", "rate", "ci_low",
                      "ci_high", "aborted"]
    if table == "tests":
        rows = [{"task": t.task, "a": labels[t.a], "b": labels[t.b], "fisher_p": t.fisher_p,
                 **({f"mcnemar_{k}": v for k, v in t.mcnemar.model_dump().items()} if t.mcnemar else {})}
                for t in out.tests]
        return rows, ["task", "a", "b", "fisher_p", "mcnemar_n", "mcnemar_both", "mcnemar_only_a", "mcnemar_only_b",
                      "mcnemar_p_value"]
    sides = [f"{s.kind} {s.id}" for s in out.sides]
    rows = [{"key": d.key, **dict(zip(sides, d.values))} for d in out.config_diff]
    return rows, ["key", *sides]
