from __future__ import annotations

from datetime import datetime

from sqlalchemy import JSON, Float, ForeignKey, Index, Integer, LargeBinary, String, Text, UniqueConstraint
from sqlalchemy.orm import Mapped, mapped_column

from backend.db import SEED, Base, UTCDateTime, utcnow


class Trial(Base):
    """One closed-loop trial (sim or real). ``outcome``/``failure_category``/``lane`` are what the
    run reported; the ``eff_*`` columns hold what counts now (the newest annotation if any), kept
    in step with the append-only annotation history so that results are one GROUP BY."""

    __tablename__ = "trials"
    __table_args__ = (Index("ix_trials_results", "method", "task", "source"), Index("ix_trials_row", "row", "task", "source"))
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    uid: Mapped[str] = mapped_column(String(64), unique=True)
    experiment_id: Mapped[int | None] = mapped_column(
        ForeignKey("experiments.id", ondelete="SET NULL"), nullable=True, index=True)
    job_id: Mapped[int | None] = mapped_column(ForeignKey("jobs.id", ondelete="SET NULL"), nullable=True, index=True)
    task: Mapped[str] = mapped_column(String(100))
    method: Mapped[str] = mapped_column(String(100))
    # the table row (backend.config_key.row_of): a variant such as fardp_eq3 has its base method in ``method`` and
    # its own name here; results group by it, so a variant is never pooled with its base method
    row: Mapped[str | None] = mapped_column(String(100), nullable=True)
    # the training seed of the network that ran it (backend.config_key.train_seed_of): replicates stay apart
    train_seed: Mapped[int | None] = mapped_column(SEED, nullable=True)
    source: Mapped[str] = mapped_column(String(10))
    seed: Mapped[int | None] = mapped_column(SEED, nullable=True)
    outcome: Mapped[str] = mapped_column(String(20))
    failure_category: Mapped[str | None] = mapped_column(String(50), nullable=True)
    lane: Mapped[str | None] = mapped_column(String(20), nullable=True)
    duration_s: Mapped[float] = mapped_column(Float, default=0.0)
    abort_reason: Mapped[str | None] = mapped_column(Text, nullable=True)
    info: Mapped[dict] = mapped_column(JSON, default=dict)
    config: Mapped[dict] = mapped_column(JSON, default=dict)
    # backend.config_key of the config (or of its job's when the trial came without one); null: no config known.
    # Results group by it, so that trials of different configs never pool silently.
    config_key: Mapped[str | None] = mapped_column(String(16), nullable=True, index=True)
    tau: Mapped[float | None] = mapped_column(Float, nullable=True)  # backend.config_key.tau_of: τ it ran with
    eff_outcome: Mapped[str] = mapped_column(String(20))
    eff_failure_category: Mapped[str | None] = mapped_column(String(50), nullable=True)
    eff_lane: Mapped[str | None] = mapped_column(String(20), nullable=True)
    annotation_count: Mapped[int] = mapped_column(Integer, default=0)
    created_by: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"), nullable=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow, index=True)


class TraceChannel(Base):
    """One channel of one trial: a packed little-endian float array, and either packed
    timestamps or a start time plus a sample rate (uniform channels need no timestamps)."""

    __tablename__ = "traces"
    __table_args__ = (UniqueConstraint("trial_id", "channel"),)
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    trial_id: Mapped[int] = mapped_column(ForeignKey("trials.id", ondelete="CASCADE"))
    channel: Mapped[str] = mapped_column(String(100))
    n: Mapped[int] = mapped_column(Integer)
    dtype: Mapped[str] = mapped_column(String(4))  # "<f4" or "<f8"
    values: Mapped[bytes] = mapped_column(LargeBinary)
    t: Mapped[bytes | None] = mapped_column(LargeBinary, nullable=True)  # "<f8" seconds, None if uniform
    t0: Mapped[float] = mapped_column(Float, default=0.0)
    rate_hz: Mapped[float | None] = mapped_column(Float, nullable=True)
    vmin: Mapped[float | None] = mapped_column(Float, nullable=True)
    vmax: Mapped[float | None] = mapped_column(Float, nullable=True)
