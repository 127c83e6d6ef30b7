"""campaigns, campaign_nodes: a campaign spec submitted to the lab and the jobs of its DAG (issue 41).

Revision ID: 0010
Revises: 0009
Create Date: 2026-12-23
"""
from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = '0010'
down_revision = '0009'
branch_labels = None
depends_on = None

UTC = sa.DateTime(timezone=True)


def upgrade() -> None:
    op.create_table(
        'campaigns',
        sa.Column('id', sa.Integer(), primary_key=True),
        sa.Column('name', sa.String(length=200), nullable=False, unique=True),
        sa.Column('spec', sa.JSON(), nullable=False),
        sa.Column('spec_text', sa.Text(), nullable=False),
        sa.Column('experiment_id', sa.Integer(), sa.ForeignKey('experiments.id', ondelete='SET NULL'), nullable=True),
        sa.Column('status', sa.String(length=20), nullable=False),
        sa.Column('created_by', sa.Integer(), sa.ForeignKey('users.id', ondelete='SET NULL'), nullable=True),
        sa.Column('created_at', UTC, nullable=False),
        sa.Column('updated_at', UTC, nullable=False),
    )
    op.create_table(
        'campaign_nodes',
        sa.Column('id', sa.Integer(), primary_key=True),
        sa.Column('campaign_id', sa.Integer(), sa.ForeignKey('campaigns.id', ondelete='CASCADE'), nullable=False),
        sa.Column('key', sa.String(length=300), nullable=False),
        sa.Column('kind', sa.String(length=20), nullable=False),
        sa.Column('row', sa.String(length=100), nullable=True),
        sa.Column('task', sa.String(length=100), nullable=False),
        sa.Column('train_seed', sa.BigInteger().with_variant(sa.Integer(), 'sqlite'), nullable=True),
        sa.Column('block', sa.String(length=50), nullable=True),
        sa.Column('tau', sa.Float(), nullable=True),
        sa.Column('job_id', sa.Integer(), sa.ForeignKey('jobs.id', ondelete='SET NULL'), nullable=True),
        sa.Column('created_at', UTC, nullable=False),
        sa.UniqueConstraint('campaign_id', 'key'),
    )
    op.create_index('ix_campaign_nodes_campaign_id', 'campaign_nodes', ['campaign_id'])


def downgrade() -> None:
    op.drop_index('ix_campaign_nodes_campaign_id', table_name='campaign_nodes')
    op.drop_table('campaign_nodes')
    op.drop_table('campaigns')
