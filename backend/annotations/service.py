"""Annotations are an append-only history. The newest one, by id, is the trial's effective
outcome/failure/lane (``Trial.eff_*``), and the history lists them by id, newest first: one key for both, so the
history's first entry is always the verdict that counts. Timestamps are taken in Python before the write and can
come out of order between concurrent writers; ids cannot, because a writer locks the trial row before its
annotation takes an id (``SELECT ... FOR UPDATE`` on PostgreSQL; SQLite serialises writers anyway), and the
effective columns are then copied from the newest row, whoever wrote it."""
from __future__ import annotations

from sqlalchemy import func, select, update
from sqlalchemy.orm import Session

from backend.annotations.models import Annotation
from backend.annotations.schemas import AnnotationIn
from backend.auth.models import User
from backend.db import utcnow
from backend.errors import AppError
from backend.trials import service as trials
from backend.trials.models import Trial
from fardp.records import FAILURE_CATEGORIES, LANES, OUTCOMES


def _check(body: AnnotationIn) -> None:
    for field, value, choices in (("outcome", body.outcome, OUTCOMES),
                                  ("failure_category", body.failure_category, FAILURE_CATEGORIES),
                                  ("lane", body.lane, LANES)):
        if (value is not None or field == "outcome") and value not in choices:
            raise AppError(f"{field}: {value!r} is not one of {list(choices)}", 422, field)
    if body.outcome == "success" and body.failure_category is not None:
        raise AppError("failure_category: a successful trial has no failure category", 422, "failure_category")


SIM_JUDGED = ("sim", "rehearsal")  # the simulator decided these outcomes; a person overrides them only on purpose


def add(session: Session, trial_id: int, body: AnnotationIn, user: User) -> Annotation:
    _check(body)
    trial = trials.get(session, trial_id)
    if trial.source in SIM_JUDGED and body.outcome != trial.outcome and not body.confirm_override:
        raise AppError(f"confirm_override: the simulator judged trial {trial_id} ({trial.source}) {trial.outcome!r}; "
                       f"to record {body.outcome!r} instead, send confirm_override=true", 409, "confirm_override",
                       extra={"judged": trial.outcome})
    session.execute(select(Trial.id).where(Trial.id == trial_id).with_for_update())  # before the id is taken
    row = Annotation(trial_id=trial_id, user_id=user.id, created_at=utcnow(), outcome=body.outcome,
                     failure_category=body.failure_category, lane=body.lane, note=body.note)
    session.add(row)
    session.flush()
    newest = session.execute(select(Annotation.outcome, Annotation.failure_category, Annotation.lane)
                             .where(Annotation.trial_id == trial_id).order_by(Annotation.id.desc()).limit(1)).one()
    count = select(func.count()).select_from(Annotation).where(Annotation.trial_id == trial_id).scalar_subquery()
    session.execute(update(Trial).where(Trial.id == trial_id).values(
        eff_outcome=newest.outcome, eff_failure_category=newest.failure_category, eff_lane=newest.lane,
        annotation_count=count))
    session.flush()
    return row


def history(session: Session, trial_id: int) -> list[tuple[Annotation, str | None]]:
    trials.get(session, trial_id)
    rows = session.execute(
        select(Annotation, User.name).outerjoin(User, User.id == Annotation.user_id)
        .where(Annotation.trial_id == trial_id).order_by(Annotation.id.desc())).all()
    return [(a, name) for a, name in rows]


def queue_stmt(task: str | None = None, method: str | None = None, experiment_id: int | None = None):
    """Real-robot trials that nobody has annotated yet, oldest first."""
    stmt = select(Trial).where(Trial.source == "real", Trial.annotation_count == 0).order_by(Trial.id)
    if task:
        stmt = stmt.where(Trial.task == task)
    if method:
        stmt = stmt.where(Trial.method == method)
    if experiment_id is not None:
        stmt = stmt.where(Trial.experiment_id == experiment_id)
    return stmt
