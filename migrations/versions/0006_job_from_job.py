"""Jobs that build on earlier jobs: jobs.from_job_id (the finished job whose run folder a job reuses read-only).
Job stages may now be "reused" (a String column: no schema change).

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-16
"""
from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = '0006'
down_revision = '0005'
branch_labels = None
depends_on = None


def upgrade() -> None:
    # a plain ADD COLUMN (no batch rebuild: on SQLite that would cascade-delete the jobs' stages); the link to
    # the source is kept by the application (the source row may be deleted: its id stays as a record)
    op.add_column('jobs', sa.Column('from_job_id', sa.Integer(), nullable=True))


def downgrade() -> None:
    op.drop_column('jobs', 'from_job_id')
