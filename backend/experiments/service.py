from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.errors import AppError, get_or_404
from backend.experiments.models import Experiment


def create(session: Session, name: str, description: str, user_id: int | None, grid: dict | None = None) -> Experiment:
    """``grid``: as checked by ``backend.experiments.grid.validate``."""
    if session.scalar(select(Experiment).where(Experiment.name == name)) is not None:
        raise AppError(f"name: an experiment named {name!r} already exists", 409, "name")
    exp = Experiment(name=name, description=description, created_by=user_id, grid=grid)
    session.add(exp)
    session.flush()
    return exp


def get(session: Session, experiment_id: int) -> Experiment:
    return get_or_404(session, Experiment, experiment_id, "experiment")


def check_exists(session: Session, experiment_id: int | None, field: str = "experiment_id") -> None:
    if experiment_id is not None and session.get(Experiment, experiment_id) is None:
        raise AppError(f"{field}: experiment {experiment_id} does not exist", 422, field)


def list_stmt():
    return select(Experiment).order_by(Experiment.id.desc())
