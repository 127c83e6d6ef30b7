"""Import a committed results file of the re-test (``benchmarks/results/*.json``, made before the lab ran
campaigns) as an experiment (``fardp-lab import-results``).

A campaign keeps one JSONL per table cell under ``<results stem>/<task>/<row>.jsonl``: a header line (task,
method, config, demos hash, commit, latency model, seed block) and one line per trial
(``fardp.eval.trial_rows``). Rows it carried over from another results file keep their JSONL in that file's folder;
importing the results .json follows each row's ``trials_file``, so they come too. Each line becomes a sim trial
of the experiment, through the same ingest as an upload (validated, idempotent on ``uid``), with its outcome,
failure category, lane, seed and duration and no traces. The cell's header is kept: its config as the trial's config
(so the trial has the config key of the run that made it), the rest (demos hash, commit, latency model, protocol,
seed block, ...) in ``info.campaign``; the row name (a variant such as ``fardp_eq3``) in ``info.row``, the per-trial
summaries (first mode, σ around contact, latency medians) in ``info``.

A trial's uid is derived from the experiment, the cell (task and row) and the seed, so importing the same file
again adds nothing. A cell whose header holds no config takes the key of the header itself: cells made under
different harnesses then stay apart in grouped results instead of pooling.

Strict, and all or nothing (the caller commits once, after every cell is in):

- every line is checked before anything is stored (``fardp.eval.trial_rows.check_row``): ``success`` must be a
  JSON boolean (``"false"`` and ``0`` are refused, not counted), ``seed`` a 64-bit integer, and so on; a bad
  line is a one-line error naming the file, the line and the field;
- a results file's ``trials_file`` must be a relative ``.jsonl`` path that stays inside the results file's
  folder (no ``..``, no absolute path, no link out of it);
- the same trials are never imported twice under two experiment names: a cell whose trials (same task, row,
  seed and config key, uids of an import) are already in another experiment is refused, naming that experiment,
  so a summary never counts them twice. Importing into the experiment that holds them is a no-op.
"""
from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

from pydantic import ValidationError
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend.errors import AppError
from backend.experiments.models import Experiment
from backend.trials.models import Trial
from backend.trials.schemas import TrialIn
from backend.config_key import config_key, row_of, trial_config_key
from fardp.records import FAILURE_CATEGORIES, LANES
from fardp.eval.trial_rows import CellFormatError, check_row, read_cell_lines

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
    carried: list = field(default_factory=list)  # unfinished trainings kept (backend.campaigns.carried.load)

    @property
    def created(self) -> int:
        return sum(c.created for c in self.cells)

    @property
    def trials(self) -> int:
        return sum(c.n for c in self.cells)


def cell_files(path: Path, rows: set[str] | None = None) -> tuple[str, list[tuple[str, Path]]]:
    """(campaign name, its cells), of ``rows`` only where given (an unknown row there is an error)."""
    name, cells = _cell_files(path)
    if rows is None:
        return name, cells

    def row(where: str, file: Path) -> str:
        try:
            return cell_of(where, read_cell_lines(file)[0])[1]
        except CellFormatError as e:
            raise AppError(str(e), 422, "file") from None

    named = [(row(w, f), w, f) for w, f in cells]
    found = dict.fromkeys(r for r, _, _ in named)
    if unknown := sorted(set(rows) - set(found)):
        raise AppError(f"{path}: no cells of the row(s) {', '.join(unknown)} (its rows: {', '.join(found)})", 422,
                       "rows")
    return name, [(w, f) for r, w, f in named if r in rows]


NOT_CELLS = ("weights", "unfinished")  # backend.campaigns.cells.WEIGHTS, backend.campaigns.carried.UNFINISHED


def _cell_files(path: Path) -> tuple[str, list[tuple[str, Path]]]:
    """(campaign name, its cells as (``<task>/<row>``, cell file)) for a cell file, a campaign folder, or its
    results .json. A results file is read for its rows' ``trials_file``: rows carried over from another file
    (made under the same protocol for an earlier file) keep their trials in that file's folder, and are cells of
    this campaign all the same. A results file that names no trials files (protocol v1) falls back to the folder
    beside it."""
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
        # a campaign folder's weights and carried unfinished runs (backend.campaigns.cells) hold no cells
        files = sorted(f for f in path.rglob("*.jsonl")
                       if f.relative_to(path).parts[0] not in NOT_CELLS)
        if files:
            return path.name, [(f.relative_to(path).with_suffix("").as_posix(), f) for f in files]
        if (path / NOT_CELLS[1]).is_dir():
            return path.name, []  # only unfinished trainings so far: the campaign goes on from them
        raise AppError(f"{path}: no cell files (<task>/<row>.jsonl) under this folder", 422, "file")
    raise AppError(f"{path}: not a campaign cell (.jsonl), a campaign folder, or a results .json with its folder",
                   422, "file")


def _results_cells(path: Path) -> list[tuple[str, Path]]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as e:
        raise AppError(f"{path}, line {e.lineno}: not a results file of the re-test ({e.msg})",
                       422, "file") from None
    except (UnicodeDecodeError, ValueError, RecursionError):
        raise AppError(f"{path}: not a results file of the re-test (not JSON text)", 422,
                       "file") from None
    results = data.get("results") if isinstance(data, dict) else None
    if not isinstance(results, dict):
        raise AppError(f"{path}, field 'results': not a results file of the re-test (no results "
                       "object)", 422, "file")
    folder = path.parent.resolve()
    cells = []
    for row, per_task in sorted(results.items()):
        if not isinstance(per_task, dict):
            raise AppError(f"{path}, field 'results.{row}': an object of tasks, not {type(per_task).__name__}",
                           422, "file")
        for task, summary in sorted(per_task.items()):
            trials = summary.get("trials_file") if isinstance(summary, dict) else None
            if not trials:
                continue
            where = f"{path}, field 'results.{row}.{task}.trials_file'"
            if not isinstance(trials, str):
                raise AppError(f"{where}: a relative path, not {type(trials).__name__}", 422, "file")
            rel = PurePosixPath(trials)
            if rel.is_absolute() or ".." in rel.parts or "\\" in trials or rel.suffix != ".jsonl":
                raise AppError(f"{where}: {trials[:200]!r} must be a relative .jsonl path inside the results "
                               "file's folder (no '..', not absolute)", 422, "file")
            file = path.parent / rel
            if not file.resolve().is_relative_to(folder):
                raise AppError(f"{where}: {trials[:200]!r} leads out of the results file's folder", 422, "file")
            if not file.is_file():
                raise AppError(f"{path}: the row {row} on {task} names {trials}, which is not there", 422, "file")
            cells.append((f"{task}/{row}", file))
    return cells


def cell_of(where: str, header: dict) -> tuple[str, str]:
    """(task, row) of a cell: those its header names (a campaign's export, ``<task>/<row>/train_seed_<k>/<block>``),
    else its path ``<task>/<row>``."""
    task, row = header.get("task"), header.get("row")
    if isinstance(task, str) and isinstance(row, str) and task and row:
        return task, row
    head, _, tail = where.rpartition("/")
    return head.rpartition("/")[2], tail


def _uid(experiment: str, cell: str, seed) -> str:
    digest = hashlib.sha256(f"{experiment}\0{cell}\0{seed}".encode()).hexdigest()
    return f"campaign_{digest[:40]}"


def _trial(line: dict, header: dict, row: str, experiment: str, experiment_id: int, where: str) -> TrialIn:
    """``where``: the cell's path in its campaign (``<task>/<row>``), which names it in the uid. ``line`` has
    passed :func:`check_row`."""
    task = line.get("task") or header.get("task")
    if not task:
        raise AppError(f"{where}: neither the trial line nor the header names a task", 422, "file")
    method = header.get("registered_method") or header.get("method") or line.get("method")
    failure = line.get("failure_category")
    success = line["success"]  # a JSON boolean (check_row)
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


def _cell_trials(file: Path, header: dict, lines: list[tuple[int, dict]], row: str, name: str, exp_id: int,
                 where: str) -> list[TrialIn]:
    """Every line of a cell as a trial, or an AppError naming the file, the line and the field."""
    if not isinstance(header.get("config") or {}, dict):
        raise AppError(f"{file}, field 'header.config': an object, not {type(header['config']).__name__}",
                       422, "file")
    for key in ("task", "method", "registered_method"):
        if header.get(key) is not None and not isinstance(header[key], str):
            raise AppError(f"{file}, field 'header.{key}': text, not {type(header[key]).__name__}", 422, "file")
    body = []
    for number, line in lines:
        try:
            body.append(_trial(check_row(line, file, number), header, row, name, exp_id, where))
        except CellFormatError as e:
            raise AppError(str(e), 422, "file") from None
        except ValidationError as e:
            err = e.errors()[0]
            field_ = ".".join(str(x) for x in err["loc"]) or "line"
            raise AppError(f"{file}, line {number}, field {field_!r}: {err['msg']}", 422, "file") from None
        except AppError as e:
            raise AppError(f"{file}, line {number}: {e.message}", e.status, "file") from None
    return body


def _imported_elsewhere(session: Session, body: list[TrialIn], exp_id: int, header_key: str | None):
    """(experiment name, how many) of an import's trials that are these same trials (task, row, seed, config key)
    in another experiment, or None."""
    first = body[0]
    key = trial_config_key(first.config, first.info) or header_key
    seeds = [t.seed for t in body]
    hit = session.execute(
        select(Experiment.name, func.count(Trial.id)).join(Experiment, Experiment.id == Trial.experiment_id)
        .where(Trial.uid.like("campaign\\_%", escape="\\"), Trial.task == first.task,
               Trial.row == row_of(first.method, first.info), Trial.config_key == key, Trial.seed.in_(seeds),
               Trial.experiment_id != exp_id)
        .group_by(Experiment.name).order_by(func.count(Trial.id).desc()).limit(1)).first()
    return (hit[0], hit[1]) if hit else None


_INDEXED = re.compile(r"^(?P<where>[^\[]+)\[(?P<i>\d+)\]")


def _ingest_error(e: AppError, file: Path, lines: list[tuple[int, dict]], where: str) -> AppError:
    """The ingest names a trial as ``<cell>[i]`` (``<cell>`` when it is the only one); the message names the
    file and the line instead."""
    m = _INDEXED.match(e.message)
    if m and m["where"] == where and int(m["i"]) < len(lines):
        return AppError(f"{file}, line {lines[int(m['i'])][0]}: {e.message[m.end():].lstrip('.:')}", e.status,
                        "file")
    if len(lines) == 1 and e.message.startswith(where):
        return AppError(f"{file}, line {lines[0][0]}: {e.message[len(where):].lstrip('.:')}", e.status, "file")
    return AppError(f"{file}: {e.message}", e.status, "file")


def import_campaign(session: Session, path: Path, experiment: str | None = None,
                    user_id: int | None = None, rows: set[str] | None = None) -> ImportReport:
    """Import every cell under ``path`` (of ``rows`` only, where given) into the experiment ``experiment``
    (default: the campaign's folder name), created if new. Idempotent: a second import of the same files creates
    nothing."""
    from backend.trials import service as trials

    name, cells = cell_files(path, rows)
    name = experiment or name
    exp = session.scalar(select(Experiment).where(Experiment.name == name))
    if exp is None:
        exp = Experiment(name=name, description=f"imported campaign ({Path(path).name}): per-trial outcomes of "
                                                f"its committed cells, no traces", created_by=user_id)
        session.add(exp)
        session.flush()
    report = ImportReport(experiment_id=exp.id, experiment=name)
    for where, file in cells:
        try:
            header, lines = read_cell_lines(file)
        except CellFormatError as e:
            raise AppError(str(e), 422, "file") from None
        if not lines:
            continue
        row = cell_of(where, header)[1]
        body = _cell_trials(file, header, lines, row, name, exp.id, where)
        header_key = None if header.get("config") else config_key({"campaign_header": header})
        elsewhere = _imported_elsewhere(session, body, exp.id, header_key)
        if elsewhere:
            raise AppError(f"{file}: {elsewhere[1]} of its trials are already imported, in experiment "
                           f"{elsewhere[0]!r}; importing them again as {name!r} would count them twice "
                           f"(import into {elsewhere[0]!r} with --experiment, where it adds nothing)", 409, "file")
        try:
            results = trials.ingest(session, body, user_id, field=where)
        except AppError as e:
            raise _ingest_error(e, file, lines, where) from None
        for stored, created in results:
            if created and stored.config_key is None:
                stored.config_key = header_key
        report.cells.append(CellReport(path=where, task=body[0].task, method=body[0].method, row=row,
                                       k=sum(t.outcome == "success" for t in body), n=len(body),
                                       created=sum(1 for _, c in results if c)))
    return report
