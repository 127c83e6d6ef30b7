"""Seeds are 64-bit (jobs.seed, trials.seed: bigint); JSON written before strict-JSON metrics loses its NaN.

Before this revision a diverged stage's NaN loss could be stored in jobs.metrics / metrics_history /
job_stages.result on SQLite (PostgreSQL refused it), and those rows then could not be served as JSON.
The data migration rewrites such values as null, which is what the worker now stores.

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-16
"""
from __future__ import annotations

import json

import sqlalchemy as sa
from alembic import op

revision = '0002'
down_revision = '0001'
branch_labels = None
depends_on = None

JSON_COLUMNS = {"jobs": ("metrics", "metrics_history"), "job_stages": ("result",), "trials": ("info", "config")}


def _finite(obj):
    if isinstance(obj, float):
        return obj if obj == obj and obj not in (float("inf"), float("-inf")) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_finite(v) for v in obj]
    return obj


def _clean_json(bind) -> None:
    for table, columns in JSON_COLUMNS.items():
        for column in columns:
            where = ""
            if bind.dialect.name == "sqlite":  # only text that can hold a NaN/Infinity token
                where = f" WHERE {column} LIKE '%NaN%' OR {column} LIKE '%Infinity%'"
            else:  # PostgreSQL's json type never accepted them: nothing to do
                continue
            rows = bind.execute(sa.text(f"SELECT id, {column} FROM {table}{where}")).all()
            for row_id, value in rows:
                data = json.loads(value) if isinstance(value, str) else value
                clean = _finite(data)
                if clean != data or json.dumps(data) != json.dumps(clean):
                    bind.execute(sa.text(f"UPDATE {table} SET {column} = :v WHERE id = :id"),
                                 {"v": json.dumps(clean, allow_nan=False), "id": row_id})


def upgrade() -> None:
    bind = op.get_bind()
    # SQLite's INTEGER already holds 64 bits (the models use BigInteger with an Integer variant there), and
    # rebuilding its tables in batch mode would cascade-delete traces: only PostgreSQL changes, in place.
    if bind.dialect.name != "sqlite":
        for table in ("jobs", "trials"):
            op.alter_column(table, 'seed', existing_type=sa.Integer(), type_=sa.BigInteger(),
                            existing_nullable=table == "trials")
    _clean_json(bind)


def downgrade() -> None:
    if op.get_bind().dialect.name != "sqlite":
        for table in ("jobs", "trials"):
            op.alter_column(table, 'seed', existing_type=sa.BigInteger(), type_=sa.Integer(),
                            existing_nullable=table == "trials")
