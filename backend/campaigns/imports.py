"""``fardp-lab import-results`` of a results file whose campaign spec is committed (``campaigns/<stem>.yaml``, or
``--spec FILE``): the cells become the trials of that campaign's experiment, and the campaign shows them (its
tables, verdicts and per-trial rows, as if its jobs had run). Every cell is checked against the spec first: a
row the spec does not name, or a cell whose stored config is not the one the spec gives that row on that task
(made under another protocol), is refused, named, and nothing is imported."""
from __future__ import annotations

from functools import partial
from pathlib import Path

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.campaigns import carried
from backend.campaigns.models import Campaign
from backend.campaigns.service import missing_cells, parse, training_overrides
from backend.db import utcnow
from backend.errors import AppError
from backend.experiments.campaign import cell_files, cell_of, import_campaign
from fardp.config import ConfigError, to_dict
from backend.config_key import config_key, train_seed_of
from fardp.eval.trial_rows import read_cell

SPECS = Path(__file__).resolve().parent.parent.parent / "campaigns"


def spec_for(results: Path) -> Path | None:
    """The committed spec of a results file: campaigns/<its stem>.yaml, if there is one."""
    path = SPECS / f"{Path(results).stem}.yaml"
    return path if path.is_file() else None


def trained_part(config: dict) -> dict:
    """A resolved config without its evaluation's settings (``eval``: seeds, latency model, weights; ``runtime``:
    the calibrated τ): what the spec fixes for a row's network. A campaign's exported cell stores the config its
    evaluation ran with, the committed re-test's cells their training's; the spec decides the latency model (the
    cell's header names it) and the τ rule, not the config."""
    return {k: v for k, v in config.items() if k not in ("eval", "runtime")}


def trained_key(cfg) -> str:
    """The config key of a resolved config's trained part: what a network's identity under a spec is."""
    return config_key(trained_part(to_dict(cfg)))


def stored_trained_key(stored: dict, where) -> str:
    """:func:`trained_key` of a config as a file stores it; one that no longer loads is refused, naming ``where``."""
    from fardp.experiment import config_from_stored

    try:
        return trained_key(config_from_stored(stored))
    except ConfigError as e:
        raise AppError(f"{where}: its stored config does not load ({e})", 422, "file") from None


def check_cells(spec, path: Path, rows: set[str] | None = None) -> None:
    _, cells = cell_files(path, rows)
    for where, file in cells:
        header, _ = read_cell(file)
        task, row = cell_of(where, header)
        if row not in spec.rows or task not in spec.tasks:
            raise AppError(f"{where}: the campaign {spec.name!r} has no row {row!r} on {task}", 422, "file")
        stored = header.get("config") or {}
        theirs = stored_trained_key(stored, where)
        seed = train_seed_of(stored) or 0
        latency = header.get("latency")
        if latency is not None and str(latency) != str(spec.latency):
            raise AppError(f"{where}: evaluated under the latency model {latency!r}, not the campaign's "
                           f"{spec.latency!r}", 422, "file")
        if theirs != trained_key(spec.config(row, task, seed)):
            raise AppError(f"{where}: made under another protocol than the campaign {spec.name!r} (its config is "
                           "not the one the spec gives this row on this task)", 422, "file")


def training_key(spec, row: str, task: str, seed: int) -> str:
    """The config key (trained part) of the training ``row`` runs on ``task`` with training seed ``seed``, as
    the campaign's job for it resolves it: what a carried unfinished run must have been trained under."""
    from fardp.experiment import load_experiment

    return trained_key(load_experiment(spec.preset, training_overrides(spec, spec.owner(row), task, seed)))


def import_into_campaign(session: Session, path: Path, spec_path: Path, user_id: int | None = None,
                         rows: set[str] | None = None, store=None):
    """The cells under ``path`` (of ``rows`` only, where given: e.g. the rows a later campaign shares with the
    re-test's file) as trials of the spec's campaign, created paused (finished if nothing is missing); the
    unfinished trainings carried in ``path/unfinished/`` (``backend.campaigns.carried``) are kept in ``store``
    for the campaign's jobs to go on from (``report.carried``: what became of each)."""
    spec = parse(Path(spec_path).read_text())
    check_cells(spec, path, rows)
    if carried.folders(path) and store is None:
        raise AppError(f"{path}: holds unfinished trainings, and no artifact store was given to keep them", 500)
    report = import_campaign(session, path, spec.name, user_id, rows)
    camp = session.scalar(select(Campaign).where(Campaign.name == spec.name))
    if camp is None:
        camp = Campaign(name=spec.name, spec=to_dict(spec), spec_text=Path(spec_path).read_text(),
                        experiment_id=report.experiment_id, status="paused", created_by=user_id,
                        created_at=utcnow(), updated_at=utcnow())
        session.add(camp)
        session.flush()
        # every cell imported: finished; some missing: paused, so that nothing starts until someone submits the
        # spec or resumes it (then only the missing cells' jobs are made, the imported ones counted as done)
        if not missing_cells(session, camp):
            camp.status = "finished"
    elif camp.experiment_id != report.experiment_id:
        raise AppError(f"campaign {spec.name!r} keeps its trials in another experiment", 409, "file")
    if store is not None:
        report.carried = carried.load(session, camp, store, path, partial(training_key, spec))
    return report, camp
