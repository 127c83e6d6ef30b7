"""jobs.dispatched_at: the job row is the outbox (null until the broker has taken the attempt's message).

Jobs that were queued before this revision were handed to the broker by the old code (or logged a failed
send): they get their updated_at, so the outbox pass re-sends them only if no worker claims them within
FARDP_RESEND_UNCLAIMED_S.

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-16
"""
from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = '0003'
down_revision = '0002'
branch_labels = None
depends_on = None


def upgrade() -> None:
    # a plain ADD COLUMN (no batch rebuild: on SQLite that would cascade-delete the jobs' stages)
    op.add_column('jobs', sa.Column('dispatched_at', sa.DateTime(timezone=True), nullable=True))
    op.execute("UPDATE jobs SET dispatched_at = updated_at")


def downgrade() -> None:
    op.drop_column('jobs', 'dispatched_at')
