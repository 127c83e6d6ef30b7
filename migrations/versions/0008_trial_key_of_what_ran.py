"""trials.config_key and trials.tau of what each trial ran (issue 44): the τ a trial recorded (info.tau) stands
in its config's runtime.tau before hashing, so a trial evaluated with another τ than its config says (``fardp
eval --tau``, or a ``runtime.tau`` the command ignored) no longer pools with the config's τ, and a trial made
before the run-time options were settled keys like one made since. Recomputed with the function new rows use
(backend.config_key.trial_config_key); no schema change.

Revision ID: 0008
Revises: 0007
Create Date: 2026-12-23
"""
from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = '0008'
down_revision = '0007'
branch_labels = None
depends_on = None

BATCH = 500


def upgrade() -> None:
    from backend.config_key import tau_of, trial_config_key

    conn = op.get_bind()
    trials = sa.table('trials', sa.column('id', sa.Integer), sa.column('config', sa.JSON),
                      sa.column('info', sa.JSON), sa.column('config_key', sa.String), sa.column('tau', sa.Float))
    last = 0
    while True:
        rows = conn.execute(sa.select(trials.c.id, trials.c.config, trials.c.info, trials.c.config_key, trials.c.tau)
                            .where(trials.c.id > last).order_by(trials.c.id).limit(BATCH)).all()
        if not rows:
            break
        for trial_id, config, info, key, tau in rows:
            # a trial without a config of its own keeps the key it has (its job's, or its campaign header's)
            new_key = trial_config_key(config, info) or key
            new_tau = tau_of(config, info)
            if (new_key, new_tau) != (key, tau):
                conn.execute(trials.update().where(trials.c.id == trial_id).values(config_key=new_key, tau=new_tau))
        last = rows[-1][0]


def downgrade() -> None:
    pass  # the keys of what ran stay: the 0007 schema reads them as well
