"""trials.row, trials.train_seed: a variant is its own row, a replicate its own network (issue 41).

``row`` is the table row a trial belongs to (``info.row``, e.g. ``fardp_eq3``, else its method), so results never
pool a variant with its base method. ``train_seed`` is the training seed of the network that ran the trial
(``info.train_seed``, else the config's ``stage1.optim.seed``), so two trainings of one config are kept apart.
Backfilled from what the trials stored, with the functions new rows use (backend.config_key).

Revision ID: 0007
Revises: 0006
Create Date: 2026-12-23
"""
from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = '0007'
down_revision = '0006'
branch_labels = None
depends_on = None

BATCH = 500


def upgrade() -> None:
    op.add_column('trials', sa.Column('row', sa.String(length=100), nullable=True))
    op.add_column('trials', sa.Column('train_seed', sa.BigInteger().with_variant(sa.Integer(), 'sqlite'), nullable=True))
    op.create_index('ix_trials_row', 'trials', ['row', 'task', 'source'])
    _backfill(op.get_bind())


def _backfill(conn) -> None:
    from backend.config_key import row_of, train_seed_of

    jobs = sa.table('jobs', sa.column('id', sa.Integer), sa.column('config', sa.JSON))
    trials = sa.table('trials', sa.column('id', sa.Integer), sa.column('job_id', sa.Integer),
                      sa.column('method', sa.String), sa.column('config', sa.JSON), sa.column('info', sa.JSON),
                      sa.column('row', sa.String), sa.column('train_seed', sa.BigInteger))
    job_configs = dict(conn.execute(sa.select(jobs.c.id, jobs.c.config)).all())
    last = 0
    while True:
        rows = conn.execute(sa.select(trials.c.id, trials.c.job_id, trials.c.method, trials.c.config, trials.c.info)
                            .where(trials.c.id > last).order_by(trials.c.id).limit(BATCH)).all()
        if not rows:
            break
        for trial_id, job_id, method, config, info in rows:
            seed = train_seed_of(config or job_configs.get(job_id), info)
            conn.execute(trials.update().where(trials.c.id == trial_id)
                         .values(row=row_of(method, info), train_seed=seed))
        last = rows[-1][0]


def downgrade() -> None:
    op.drop_index('ix_trials_row', table_name='trials')
    op.drop_column('trials', 'train_seed')
    op.drop_column('trials', 'row')
