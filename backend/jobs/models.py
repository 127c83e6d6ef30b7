from __future__ import annotations

from datetime import datetime
from typing import Optional

from sqlalchemy import JSON, Boolean, Float, ForeignKey, Integer, String, Text, UniqueConstraint
from sqlalchemy.orm import Mapped, mapped_column, relationship

from backend.db import SEED, Base, UTCDateTime, utcnow

JOB_STATES = ("queued", "running", "succeeded", "failed", "cancelled", "lost")
FINAL_STATES = ("succeeded", "failed", "cancelled", "lost")
STAGE_STATES = ("pending", "running", "succeeded", "skipped", "reused", "failed", "cancelled")
# a skipped stage (nothing to train for this method) is done, not run; a reused one is the source job's
# (from_job): its outputs are linked read-only into this job's run folder (backend.jobs.reuse)
STAGE_DONE = ("succeeded", "skipped", "reused")


class Job(Base):
    """The source of truth for a job: the broker only delivers ``(job id, attempt)``."""

    __tablename__ = "jobs"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    experiment_id: Mapped[int | None] = mapped_column(
        ForeignKey("experiments.id", ondelete="SET NULL"), nullable=True, index=True)
    task: Mapped[str] = mapped_column(String(100), index=True)
    method: Mapped[str] = mapped_column(String(100), index=True)
    preset: Mapped[str] = mapped_column(String(200))
    overrides: Mapped[list] = mapped_column(JSON, default=list)
    seed: Mapped[int] = mapped_column(SEED, default=0)
    config: Mapped[dict] = mapped_column(JSON, default=dict)  # resolved config, stored verbatim
    config_key: Mapped[str | None] = mapped_column(String(16), nullable=True, index=True)  # backend.config_key
    status: Mapped[str] = mapped_column(String(20), default="queued", index=True)
    cancel_requested: Mapped[bool] = mapped_column(Boolean, default=False)
    attempt: Mapped[int] = mapped_column(Integer, default=1)  # a delivery for another attempt is stale
    worker: Mapped[str | None] = mapped_column(String(200), nullable=True)
    heartbeat_at: Mapped[datetime | None] = mapped_column(UTCDateTime(), nullable=True)
    # the outbox: null until the broker has taken this attempt's message (backend.jobs.dispatch)
    dispatched_at: Mapped[datetime | None] = mapped_column(UTCDateTime(), nullable=True)
    current_stage: Mapped[str | None] = mapped_column(String(50), nullable=True)
    progress: Mapped[float] = mapped_column(Float, default=0.0)  # over all stages, 0..1
    message: Mapped[str] = mapped_column(Text, default="")
    metrics: Mapped[dict] = mapped_column(JSON, default=dict)  # newest metrics dict of the running stage
    metrics_history: Mapped[list] = mapped_column(JSON, default=list)  # capped, each entry names its stage
    log_tail: Mapped[str] = mapped_column(Text, default="")
    error: Mapped[str | None] = mapped_column(Text, nullable=True)
    workdir: Mapped[str | None] = mapped_column(String(500), nullable=True)  # on its worker's disk (scratch)
    # the Celery queue the job waits on or runs from: the queue of its next stage (backend.jobs.routing)
    queue: Mapped[str | None] = mapped_column(String(100), nullable=True, index=True)
    # the experiment grid cell this job runs ({"method", "task", "override_set"}), null outside a grid
    grid_cell: Mapped[dict | None] = mapped_column(JSON, nullable=True)
    # the finished job whose run folder this one builds on (its earlier stages reused read-only), if any
    from_job_id: Mapped[int | None] = mapped_column(Integer, nullable=True)
    created_by: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"), nullable=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow, index=True)
    started_at: Mapped[datetime | None] = mapped_column(UTCDateTime(), nullable=True)
    finished_at: Mapped[datetime | None] = mapped_column(UTCDateTime(), nullable=True)
    updated_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow, index=True)
    stages: Mapped[list["JobStage"]] = relationship(
        back_populates="job", order_by="JobStage.position", cascade="all, delete-orphan")
    creator: Mapped[Optional["User"]] = relationship("User", lazy="selectin", viewonly=True)  # noqa: F821

    @property
    def launched_by(self) -> str | None:
        """The name of the user who launched the job (its token's user), for the job page."""
        return self.creator.name if self.creator is not None else None

    @property
    def from_job(self) -> int | None:
        return self.from_job_id


class JobStage(Base):
    __tablename__ = "job_stages"
    __table_args__ = (UniqueConstraint("job_id", "position"),)
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    job_id: Mapped[int] = mapped_column(ForeignKey("jobs.id", ondelete="CASCADE"), index=True)
    position: Mapped[int] = mapped_column(Integer)
    name: Mapped[str] = mapped_column(String(50))
    status: Mapped[str] = mapped_column(String(20), default="pending")
    progress: Mapped[float] = mapped_column(Float, default=0.0)
    result: Mapped[dict | None] = mapped_column(JSON, nullable=True)
    queue: Mapped[str | None] = mapped_column(String(100), nullable=True)  # the machine kind it runs on
    host: Mapped[str | None] = mapped_column(String(200), nullable=True)  # the worker that ran it (host:pid)
    started_at: Mapped[datetime | None] = mapped_column(UTCDateTime(), nullable=True)
    finished_at: Mapped[datetime | None] = mapped_column(UTCDateTime(), nullable=True)
    job: Mapped[Job] = relationship(back_populates="stages")


class WorkerBeat(Base):
    """A live worker process and the queues it serves, beating every ``heartbeat_interval_s``
    (``backend.worker.presence``; read by ``backend.jobs.presence``): how the lab tells that no live worker serves a job's queue."""

    __tablename__ = "workers"
    name: Mapped[str] = mapped_column(String(200), primary_key=True)  # host:pid
    host: Mapped[str] = mapped_column(String(200))
    queues: Mapped[list] = mapped_column(JSON, default=list)
    started_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)
    heartbeat_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow, index=True)
