"""carried_runs: unfinished trainings carried from another lab as files, waiting for their campaign node's job.

Revision ID: 0013
Revises: 0012
Create Date: 2026-12-25
"""
from __future__ import annotations

import sqlalchemy as sa
from alembic import op


revision = '0013'
down_revision = '0012'
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        'carried_runs',
        sa.Column('id', sa.Integer(), primary_key=True),
        sa.Column('campaign_id', sa.Integer(), sa.ForeignKey('campaigns.id', ondelete='CASCADE'), nullable=False),
        sa.Column('key', sa.String(300), nullable=False),
        sa.Column('manifest', sa.JSON(), nullable=False),
        sa.Column('files', sa.JSON(), nullable=False),
        sa.Column('job_id', sa.Integer(), sa.ForeignKey('jobs.id', ondelete='SET NULL'), nullable=True),
        sa.Column('created_at', sa.DateTime(timezone=True), nullable=False),
        sa.UniqueConstraint('campaign_id', 'key'))
    op.create_index('ix_carried_runs_campaign_id', 'carried_runs', ['campaign_id'])


def downgrade() -> None:
    op.drop_index('ix_carried_runs_campaign_id', 'carried_runs')
    op.drop_table('carried_runs')
