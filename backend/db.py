"""Engine, session factory and the declarative base that every domain's models share.

SQLite is the embedded default: API, worker and broker processes share its files, so every
connection gets WAL journaling and a busy timeout, and write transactions stay short.
"""
from __future__ import annotations

from datetime import datetime, timezone

from sqlalchemy import BigInteger, DateTime, Engine, Integer, MetaData, create_engine, event
from sqlalchemy.orm import DeclarativeBase, Session, sessionmaker
from sqlalchemy.types import TypeDecorator

# Deterministic constraint names so that Alembic revisions are stable on every backend.
NAMING = {
    "ix": "ix_%(column_0_label)s",
    "uq": "uq_%(table_name)s_%(column_0_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}


# 64-bit seeds: bigint on PostgreSQL; SQLite's INTEGER is 64-bit already (and must stay INTEGER there).
SEED = BigInteger().with_variant(Integer(), "sqlite")


class Base(DeclarativeBase):
    metadata = MetaData(naming_convention=NAMING)


class UTCDateTime(TypeDecorator):
    """Timezone-aware UTC datetimes on every backend (SQLite drops the zone otherwise)."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value, dialect):
        if value is not None and value.tzinfo is None:
            raise ValueError("naive datetime; use utcnow()")
        return value.astimezone(timezone.utc) if value is not None else None

    def process_result_value(self, value, dialect):
        if value is not None and value.tzinfo is None:
            value = value.replace(tzinfo=timezone.utc)
        return value


def utcnow() -> datetime:
    return datetime.now(timezone.utc)


def make_engine(url: str, busy_timeout_ms: int = 30_000) -> Engine:
    if url.startswith("sqlite"):
        engine = create_engine(url, connect_args={"timeout": busy_timeout_ms / 1000, "check_same_thread": False})

        @event.listens_for(engine, "connect")
        def _sqlite_pragmas(dbapi_conn, _record):
            cur = dbapi_conn.cursor()
            cur.execute("PRAGMA journal_mode=WAL")
            cur.execute(f"PRAGMA busy_timeout={int(busy_timeout_ms)}")
            cur.execute("PRAGMA foreign_keys=ON")
            cur.execute("PRAGMA synchronous=NORMAL")  # safe with WAL; a crash loses no committed txn
            cur.close()

        return engine
    return create_engine(url, pool_pre_ping=True, pool_size=10, max_overflow=20)


def make_session_factory(engine: Engine) -> sessionmaker[Session]:
    return sessionmaker(bind=engine, expire_on_commit=False)



def _target(fk_column):
    (fk,) = fk_column.property.columns[0].foreign_keys
    return fk.column


def referenced_row(session: Session, fk_column, value):
    """The row that a foreign-key column's value points at, or None: a domain reads or checks a row of a domain
    above it (a trial its job, a job its experiment) through the schema's foreign key, without importing that
    domain (the backend's layer order, ``pyproject.toml``)."""
    from sqlalchemy import select

    target = _target(fk_column)
    return session.execute(select(target.table).where(target == value)).first()


def check_reference(session: Session, fk_column, value, field: str) -> None:
    """Refuse (422, naming ``field``) a set foreign key whose row does not exist ("experiment 7 does not exist")."""
    from backend.errors import AppError

    if value is not None and referenced_row(session, fk_column, value) is None:
        noun = _target(fk_column).table.name.removesuffix("s")
        raise AppError(f"{field}: {noun} {value} does not exist", 422, field)
