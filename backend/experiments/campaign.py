"""Import a campaign made by ``benchmarks/paper_tables.py`` as an experiment (``fardp-lab import-results``).

A campaign keeps one JSONL per table cell under ``<results stem>/<task>/<row>.jsonl``: a header line (task,
method, config, demos hash, commit, latency model, seed block) and one line per trial
(``fardp.eval.trial_rows``). Rows it carried over from another results file (``--adopt-from``) keep their
JSONL in that file's folder; importing the results .json follows each row's ``trials_file``, so they come too. Each line becomes a sim trial of the experiment, through the same ingest as an
upload (validated, idempotent on ``uid``), with its outcome, failure category, lane, seed and duration and no
traces. The cell's header is kept: its config as the trial's config (so the trial has the config key of the run
that made it), the rest (demos hash, commit, latency model, protocol, seed block, ...) in ``info.campaign``;
the row name (a variant such as ``fardp_eq3``) in ``info.row``, the per-trial summaries (first mode, σ around
contact, latency medians) in ``info``.

A trial's uid is derived from the experiment, the cell (task and row) and the seed, so importing the same file
again adds nothing. A cell whose header holds no config takes the key of the header itself: cells made under
different harnesses then stay apart in grouped results instead of pooling.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.errors import AppError
from backend.experiments.models import Experiment
from backend.trials.models import Trial
from backend.trials.schemas import TrialIn
from fardp.config_key import config_key
from fardp.eval.records import FAILURE_CATEGORIES, LANES
from fardp.eval.trial_rows import read_cell

# per-trial summaries of a campaign line that the trial keeps in info (the outcome fields have columns)
SUMMARY_FIELDS = ("failure_detail", "first_mode", "pre_contact_l_share", "sigma_pre_contact_mean",
                  "sigma_in_contact_mean", "latency_charged_median_ms", "latency_measured_median_ms", "tau")


@dataclass
class CellReport:
    path: str
    task: str
    method: str
    row: str
    k: int
    n: int
    created: int


@dataclass
class ImportReport:
    experiment_id: int
    experiment: str
    cells: list[CellReport] = field(default_factory=list)

    @property
    def created(self) -> int:
        return sum(c.created for c in self.cells)

    @property
    def trials(self) -> int:
        return sum(c.n for c in self.cells)


def cell_files(path: Path) -> tuple[str, list[tuple[str, Path]]]:
    """(campaign name, its cells as (``<task>/<row>``, cell file)) for a cell file, a campaign folder, or its
    results .json. A results file is read for its rows' ``trials_file``: rows carried over from another file
    (``paper_tables.py --adopt-from``) keep their trials in that file's folder, and are cells of this campaign
    all the same. A results file that names no trials files (protocol v1) falls back to the folder beside it."""
    path = Path(path)
    if path.suffix == ".json" and path.is_file():
        cells = _results_cells(path)
        if cells:
            return path.stem, cells
        path = path.with_suffix("")  # results.json -> results/<task>/<row>.jsonl
    if path.is_file() and path.suffix == ".jsonl":
        root = path.parent.parent
        return f"{root.name}/{path.parent.name}/{path.stem}", [(f"{path.parent.name}/{path.stem}", path)]
    if path.is_dir():
        files = sorted(path.rglob("*.jsonl"))
        if files:
            return path.name, [(f.relative_to(path).with_suffix("").as_posix(), f) for f in files]
        raise AppError(f"{path}: no cell files (<task>/<row>.jsonl) under this folder", 422, "file")
    raise AppError(f"{path}: not a campaign cell (.jsonl), a campaign folder, or a results .json with its folder",
                   422, "file")


def _results_cells(path: Path) -> list[tuple[str, Path]]:
    try:
        results = json.loads(path.read_text()).get("results") or {}
    except (json.JSONDecodeError, AttributeError) as e:
        raise AppError(f"{path}: not a results file of benchmarks/paper_tables.py ({e})", 422, "file") from e
    cells = []
    for row, per_task in sorted(results.items()):
        for task, summary in sorted((per_task or {}).items()):
            trials = (summary or {}).get("trials_file")
            if not trials:
                continue
            file = path.parent / trials
            if not file.is_file():
                raise AppError(f"{path}: the row {row} on {task} names {trials}, which is not there", 422, "file")
            cells.append((f"{task}/{row}", file))
    return cells


def _uid(experiment: str, cell: str, seed) -> str:
    digest = hashlib.sha256(f"{experiment}\0{cell}\0{seed}".encode()).hexdigest()
    return f"campaign_{digest[:40]}"


def _trial(line: dict, header: dict, row: str, experiment: str, experiment_id: int, where: str) -> TrialIn:
    """``where``: the cell's path in its campaign (``<task>/<row>``), which names it in the uid."""
    task = line.get("task") or header.get("task")
    if not task:
        raise AppError(f"{where}: neither the trial line nor the header names a task", 422, "file")
    method = header.get("registered_method") or header.get("method") or line.get("method")
    if "success" not in line or "seed" not in line:
        raise AppError(f"{where}: a trial line needs success and seed", 422, "file")
    failure = line.get("failure_category")
    success = bool(line["success"])
    info = {"row": row, "cell": where, "campaign": {k: v for k, v in header.items() if k != "config"}}
    info.update({k: line[k] for k in SUMMARY_FIELDS if line.get(k) is not None})
    if failure is not None and failure not in FAILURE_CATEGORIES:
        info["failure_category_raw"] = failure  # kept, and counted as "other"
        failure = "other"
    lane = line.get("lane") if line.get("lane") in LANES else None
    return TrialIn(uid=_uid(experiment, where, line["seed"]), task=task, method=method,
                   outcome="success" if success else "failure", source="sim", seed=line["seed"],
                   failure_category=None if success else failure, lane=lane,
                   duration_s=float(line.get("duration_s") or 0.0), info=info, config=header.get("config") or {},
                   experiment_id=experiment_id)


def import_campaign(session: Session, path: Path, experiment: str | None = None,
                    user_id: int | None = None) -> ImportReport:
    """Import every cell under ``path`` into the experiment ``experiment`` (default: the campaign's folder name),
    created if new. Idempotent: a second import of the same files creates nothing."""
    from backend.trials import service as trials

    name, cells = cell_files(path)
    name = experiment or name
    exp = session.scalar(select(Experiment).where(Experiment.name == name))
    if exp is None:
        exp = Experiment(name=name, description=f"imported campaign ({Path(path).name}): per-trial outcomes from "
                                                f"benchmarks/paper_tables.py, no traces", created_by=user_id)
        session.add(exp)
        session.flush()
    report = ImportReport(experiment_id=exp.id, experiment=name)
    for where, file in cells:
        header, lines = read_cell(file)
        if not lines:
            continue
        row = where.rsplit("/", 1)[-1]
        body = [_trial(line, header, row, name, exp.id, where) for line in lines]
        results = trials.ingest(session, body, user_id, field=where)
        header_key = None if header.get("config") else config_key({"campaign_header": header})
        for row, created in results:
            if created and row.config_key is None:
                row.config_key = header_key
        report.cells.append(CellReport(path=where, task=body[0].task, method=body[0].method, row=row,
                                       k=sum(t.outcome == "success" for t in body), n=len(body),
                                       created=sum(1 for _, c in results if c)))
    return report
