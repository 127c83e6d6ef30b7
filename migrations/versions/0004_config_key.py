"""trials.config_key, trials.tau, jobs.config_key: results group by config (issue 22).

Backfilled from the configs already stored, with the same function new rows use (backend.config_key): a trial
without a config of its own takes its job's key; τ is the one the trial recorded (info.tau), else its
config's stage2.tau.

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-16
"""
from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = '0004'
down_revision = '0003'
branch_labels = None
depends_on = None

BATCH = 500


def upgrade() -> None:
    # plain ADD COLUMNs (no batch rebuild: on SQLite that would cascade-delete the jobs' stages)
    op.add_column('jobs', sa.Column('config_key', sa.String(length=16), nullable=True))
    op.create_index('ix_jobs_config_key', 'jobs', ['config_key'])
    op.add_column('trials', sa.Column('config_key', sa.String(length=16), nullable=True))
    op.add_column('trials', sa.Column('tau', sa.Float(), nullable=True))
    op.create_index('ix_trials_config_key', 'trials', ['config_key'])
    _backfill(op.get_bind())


def _backfill(conn) -> None:
    from backend.config_key import config_key, tau_of

    jobs = sa.table('jobs', sa.column('id', sa.Integer), sa.column('config', sa.JSON),
                    sa.column('config_key', sa.String))
    trials = sa.table('trials', sa.column('id', sa.Integer), sa.column('job_id', sa.Integer),
                      sa.column('config', sa.JSON), sa.column('info', sa.JSON),
                      sa.column('config_key', sa.String), sa.column('tau', sa.Float))
    job_keys = {}
    for job_id, config in conn.execute(sa.select(jobs.c.id, jobs.c.config)):
        job_keys[job_id] = config_key(config)
        if job_keys[job_id]:
            conn.execute(jobs.update().where(jobs.c.id == job_id).values(config_key=job_keys[job_id]))
    last = 0
    while True:
        rows = conn.execute(sa.select(trials.c.id, trials.c.job_id, trials.c.config, trials.c.info)
                            .where(trials.c.id > last).order_by(trials.c.id).limit(BATCH)).all()
        if not rows:
            break
        for trial_id, job_id, config, info in rows:
            key = config_key(config) or job_keys.get(job_id)
            tau = tau_of(config, info)
            if key or tau is not None:
                conn.execute(trials.update().where(trials.c.id == trial_id).values(config_key=key, tau=tau))
        last = rows[-1][0]


def downgrade() -> None:
    op.drop_index('ix_trials_config_key', table_name='trials')
    op.drop_column('trials', 'tau')
    op.drop_column('trials', 'config_key')
    op.drop_index('ix_jobs_config_key', table_name='jobs')
    op.drop_column('jobs', 'config_key')
