"""An experiment's grid: its cells, their validation, launching one job per cell through the job service,
and the grid's progress (cells x job status)."""
from __future__ import annotations

from collections import Counter
from itertools import product

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend.db import utcnow
from backend.errors import AppError
from backend.experiments.models import Experiment
from backend.experiments.schemas import MAX_CELLS, CellResult, ExperimentGrid, GridCell, GridProgress
from backend.jobs import reuse
from backend.jobs import service as jobs
from backend.jobs.models import Job
from backend.jobs.schemas import JobCreate
from backend.results.tally import Tally
from backend.trials.models import Trial
from fardp.vocabulary.tasks import TASK_NAMES
from fardp.policies.registry import method_names
from fardp.seeds import BLOCKS


def cells(grid: dict) -> list[dict]:
    """Every (method, task, override set) of a grid, in the order the page draws them."""
    return [{"method": m, "task": t, "override_set": i}
            for m, t, i in product(grid["methods"], grid["tasks"], range(len(grid["override_sets"])))]


def cell_overrides(grid: dict, cell: dict) -> list[str]:
    """The cell's override set, then the grid's eval trials and seeds (the grid decides those, for every cell
    alike, so that all cells run the same seeds)."""
    block = BLOCKS[grid["seed_block"]]
    return [*grid["override_sets"][cell["override_set"]], f"eval.trials={grid['trials']}",
            f"eval.seed_start={block.start}"]


def _job_body(grid: dict, cell: dict, experiment_id: int | None) -> JobCreate:
    return JobCreate(task=cell["task"], method=cell["method"], preset=grid["preset"],
                     overrides=cell_overrides(grid, cell), stages=grid["stages"], experiment_id=experiment_id)


def validate(session: Session, grid: ExperimentGrid, settings) -> dict:
    """Check the whole grid before anything is stored: names, sizes, the seed block, and every override set
    resolved as its jobs will be (a bad override names its set: ``grid.override_sets[1]: ...``)."""
    for field, values, known in (("methods", grid.methods, method_names()), ("tasks", grid.tasks, TASK_NAMES)):
        for i, v in enumerate(values):
            if v not in known:
                raise AppError(f"grid.{field}[{i}]: {v!r} is not one of {list(known)}", 422, f"grid.{field}")
        if len(set(values)) != len(values):
            raise AppError(f"grid.{field}: a value appears twice", 422, f"grid.{field}")
    if grid.seed_block not in BLOCKS:
        raise AppError(f"grid.seed_block: {grid.seed_block!r} is not one of {list(BLOCKS)}", 422, "grid.seed_block")
    block = BLOCKS[grid.seed_block]
    if grid.trials > block.size:
        raise AppError(f"grid.trials: the {block.name} block holds {block.size} seeds, fewer than {grid.trials}",
                       422, "grid.trials")
    n = len(grid.methods) * len(grid.tasks) * len(grid.override_sets)
    if n > MAX_CELLS:
        raise AppError(f"grid: {n} cells, more than the {MAX_CELLS} one experiment may launch", 422, "grid")
    data = grid.model_dump()
    bad_sets, errors = [], []
    for i in range(len(grid.override_sets)):
        body = _job_body(data, {"method": grid.methods[0], "task": grid.tasks[0], "override_set": i}, None)
        try:
            preset, _ = jobs.validate(session, body, settings)
        except AppError as e:  # a job field of the grid: overrides come from the set, the rest from the grid
            if e.field != "overrides":
                raise AppError(f"grid.{e.message}", e.status, f"grid.{(e.field or 'preset').split('[')[0]}") from None
            # every bad set is reported, not only the first: a form shows each beside its line
            bad_sets.append(f"grid.override_sets[{i}]: {e.message}")
            errors += [{**err, "set": i} for err in e.extra.get("errors") or [{"override": None, "key": "overrides",
                                                                                  "msg": e.message}]]
    if bad_sets:
        raise AppError("; ".join(bad_sets), 422, "grid.override_sets", extra={"errors": errors})
    for method in grid.methods:  # every cell's job runs these stages with no source job to reuse from
        try:
            reuse.check_runnable(grid.stages, method, [], None)
        except AppError as e:
            raise AppError(f"grid.{e.message} (method {method})", e.status, "grid.stages", extra=e.extra) from None
    data["preset"] = preset
    return data


def launch(session: Session, exp: Experiment, user_id: int | None, dispatcher, settings) -> GridProgress:
    """Queue one job per cell (each sent to the broker after the commit, like any job). Idempotent: a grid that
    was launched is not launched again (a double click, a retried request); the answer is its progress."""
    if exp.grid is None:
        raise AppError(f"experiment {exp.id} has no grid to launch", 409)
    if exp.launched_at is not None:
        return progress(session, exp)
    for cell in cells(exp.grid):
        job = jobs.create(session, _job_body(exp.grid, cell, exp.id), user_id, dispatcher, settings)
        job.grid_cell = cell
    exp.launched_at = utcnow()
    session.flush()
    return progress(session, exp)


def progress(session: Session, exp: Experiment) -> GridProgress:
    rows = session.execute(select(Job.id, Job.status, Job.progress, Job.grid_cell)
                           .where(Job.experiment_id == exp.id).order_by(Job.id)).all()
    by_cell = {}
    others = []
    for job_id, status, prog, cell in rows:
        key = (cell["method"], cell["task"], cell["override_set"]) if cell else None
        if key is None or key in by_cell:
            others.append(job_id)
        else:
            by_cell[key] = (job_id, status, prog)
    tallies = _results(session, [job_id for job_id, *_ in by_cell.values()])
    out = []
    for cell in (cells(exp.grid) if exp.grid else []):
        job_id, status, prog = by_cell.get((cell["method"], cell["task"], cell["override_set"]), (None, None, None))
        tally = tallies.get(job_id)
        out.append(GridCell(**cell, overrides=exp.grid["override_sets"][cell["override_set"]], job_id=job_id,
                            status=status, progress=prog, result=CellResult(**tally.fields()) if tally else None))
    # a launched cell without a job: its job was moved out of the experiment
    counts = Counter(c.status or ("no job" if exp.launched_at else "not launched") for c in out)
    return GridProgress(experiment_id=exp.id, launched_at=exp.launched_at, cells=out,
                        counts=dict(counts.most_common()),
                        other_jobs=others)


def _results(session: Session, job_ids: list[int]) -> dict[int, Tally]:
    """Success k/n (aborted apart) of each job's trials, as annotated: one GROUP BY for the whole grid."""
    tallies: dict[int, Tally] = {}
    if not job_ids:
        return tallies
    for job_id, outcome, count in session.execute(
            select(Trial.job_id, Trial.eff_outcome, func.count()).where(Trial.job_id.in_(job_ids))
            .group_by(Trial.job_id, Trial.eff_outcome)):
        tallies.setdefault(job_id, Tally()).add(outcome, count)
    return tallies
