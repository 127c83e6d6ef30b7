"""Workers on many machines: run_files (each run folder file as the artifact store holds it), workers (live worker
processes and their queues), jobs.queue, job_stages.queue and job_stages.host.

Revision ID: 0011
Revises: 0010
Create Date: 2026-12-23
"""
from __future__ import annotations

import sqlalchemy as sa
from alembic import op


revision = '0011'
down_revision = '0010'
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        'run_files',
        sa.Column('id', sa.Integer(), primary_key=True),
        sa.Column('job_id', sa.Integer(), sa.ForeignKey('jobs.id', ondelete='CASCADE'), nullable=False),
        sa.Column('path', sa.String(500), nullable=False),
        sa.Column('key', sa.String(500), nullable=False),
        sa.Column('sha256', sa.String(64), nullable=False),
        sa.Column('size_bytes', sa.BigInteger(), nullable=False),
        sa.Column('updated_at', sa.DateTime(timezone=True), nullable=False),
        sa.UniqueConstraint('job_id', 'path'))
    op.create_index('ix_run_files_job_id', 'run_files', ['job_id'])
    op.create_table(
        'workers',
        sa.Column('name', sa.String(200), primary_key=True),
        sa.Column('host', sa.String(200), nullable=False),
        sa.Column('queues', sa.JSON(), nullable=False),
        sa.Column('started_at', sa.DateTime(timezone=True), nullable=False),
        sa.Column('heartbeat_at', sa.DateTime(timezone=True), nullable=False))
    op.create_index('ix_workers_heartbeat_at', 'workers', ['heartbeat_at'])
    # plain ADD COLUMNs (no batch rebuild: on SQLite that would cascade-delete the jobs' stages)
    op.add_column('jobs', sa.Column('queue', sa.String(100), nullable=True))
    op.create_index('ix_jobs_queue', 'jobs', ['queue'])
    op.add_column('job_stages', sa.Column('queue', sa.String(100), nullable=True))
    op.add_column('job_stages', sa.Column('host', sa.String(200), nullable=True))


def downgrade() -> None:
    op.drop_column('job_stages', 'host')
    op.drop_column('job_stages', 'queue')
    op.drop_index('ix_jobs_queue', 'jobs')
    op.drop_column('jobs', 'queue')
    op.drop_index('ix_workers_heartbeat_at', 'workers')
    op.drop_table('workers')
    op.drop_index('ix_run_files_job_id', 'run_files')
    op.drop_table('run_files')
