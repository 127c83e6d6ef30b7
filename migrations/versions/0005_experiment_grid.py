"""Experiment grids: experiments.grid (the methods x tasks x override sets launched as one job per cell),
experiments.launched_at, and jobs.grid_cell (the cell a job runs). Job stages may now be "skipped" (a
String column: no schema change).

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-16
"""
from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = '0005'
down_revision = '0004'
branch_labels = None
depends_on = None


def upgrade() -> None:
    # plain ADD COLUMNs (no batch rebuild: on SQLite that would cascade-delete the jobs' stages)
    op.add_column('experiments', sa.Column('grid', sa.JSON(), nullable=True))
    op.add_column('experiments', sa.Column('launched_at', sa.DateTime(timezone=True), nullable=True))
    op.add_column('jobs', sa.Column('grid_cell', sa.JSON(), nullable=True))


def downgrade() -> None:
    op.drop_column('jobs', 'grid_cell')
    op.drop_column('experiments', 'launched_at')
    op.drop_column('experiments', 'grid')
