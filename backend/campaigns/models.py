from __future__ import annotations

from datetime import datetime

from sqlalchemy import JSON, Float, ForeignKey, Integer, String, Text, UniqueConstraint
from sqlalchemy.orm import Mapped, mapped_column

from backend.db import SEED, Base, UTCDateTime, utcnow

CAMPAIGN_STATES = ("running", "paused", "finished")
NODE_KINDS = ("demos", "train", "distil", "calibrate", "eval")


class Campaign(Base):
    """A campaign spec submitted to the lab (``fardp.campaign.spec``): its jobs and trials are those of its
    experiment; ``spec`` is the validated spec as submitted (extended in place by a later submission of the
    same name that keeps its protocol)."""

    __tablename__ = "campaigns"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(200), unique=True)
    spec: Mapped[dict] = mapped_column(JSON)
    spec_text: Mapped[str] = mapped_column(Text, default="")  # the YAML as submitted last
    experiment_id: Mapped[int | None] = mapped_column(ForeignKey("experiments.id", ondelete="SET NULL"),
                                                      nullable=True)
    status: Mapped[str] = mapped_column(String(20), default="running")
    # the part its last submission asked to run now ({"rows": [...], "tasks": [...], "train_seeds": [...]}, each
    # optional), None for all of it: a frozen spec run a piece at a time on the machines there are
    scope: Mapped[dict | None] = mapped_column(JSON, nullable=True)
    created_by: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"), nullable=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)


class CampaignNode(Base):
    """One job of a campaign's DAG: the demos of a task, a training (owning row, task, training seed), a
    distillation on another row's Stage 1, a τ calibration run, or the evaluation of one cell on one block. A node
    is made once: resuming or extending a campaign creates only the nodes it lacks."""

    __tablename__ = "campaign_nodes"
    __table_args__ = (UniqueConstraint("campaign_id", "key"),)
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    campaign_id: Mapped[int] = mapped_column(ForeignKey("campaigns.id", ondelete="CASCADE"), index=True)
    key: Mapped[str] = mapped_column(String(300))  # e.g. "eval/fardp_eq3/dual_box_flip/1/final"
    kind: Mapped[str] = mapped_column(String(20))
    row: Mapped[str | None] = mapped_column(String(100), nullable=True)
    task: Mapped[str] = mapped_column(String(100))
    train_seed: Mapped[int | None] = mapped_column(SEED, nullable=True)
    block: Mapped[str | None] = mapped_column(String(50), nullable=True)
    tau: Mapped[float | None] = mapped_column(Float, nullable=True)
    job_id: Mapped[int | None] = mapped_column(ForeignKey("jobs.id", ondelete="SET NULL"), nullable=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)


class CarriedRun(Base):
    """An unfinished training (or distillation) of the campaign carried from another lab as files
    (``backend.campaigns.carried``): its run folder's files, stored in this lab's artifact store, wait here until
    the campaign makes that node's job, which then starts from them (``job_id``) instead of from step 0."""

    __tablename__ = "carried_runs"
    __table_args__ = (UniqueConstraint("campaign_id", "key"),)
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    campaign_id: Mapped[int] = mapped_column(ForeignKey("campaigns.id", ondelete="CASCADE"), index=True)
    key: Mapped[str] = mapped_column(String(300))  # the node, e.g. "train/fardp/dual_button_press/1"
    manifest: Mapped[dict] = mapped_column(JSON)  # its carried.json: config, demos' sha256, step, source
    files: Mapped[list] = mapped_column(JSON)  # [{"path", "key", "sha256", "size"}]: listed in the job's run folder
    job_id: Mapped[int | None] = mapped_column(ForeignKey("jobs.id", ondelete="SET NULL"), nullable=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)
