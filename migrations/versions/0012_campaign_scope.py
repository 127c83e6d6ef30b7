"""campaigns.scope: the part of a campaign its last submission asked to run now (rows, tasks, training seeds), or
null for all of it.

Revision ID: 0012
Revises: 0011
Create Date: 2026-12-24
"""
from __future__ import annotations

import sqlalchemy as sa
from alembic import op


revision = '0012'
down_revision = '0011'
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.add_column('campaigns', sa.Column('scope', sa.JSON(), nullable=True))


def downgrade() -> None:
    op.drop_column('campaigns', 'scope')
