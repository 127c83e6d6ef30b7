"""Fixtures for the lab service tests.

``db_url`` runs a test on SQLite and, when ``FARDP_TEST_POSTGRES_URL`` is set (``.ci/run``
sets it), on PostgreSQL in a schema of its own that is dropped afterwards. Migrations are
applied once per backend and session; tables are emptied between tests.
"""
from __future__ import annotations

import uuid
from urllib.parse import quote

import pytest
from sqlalchemy import text

from backend.db import make_engine
from backend.migrate import upgrade
from backend.models import Base

from lab_env import NO_POSTGRES, POSTGRES_URL


def postgres_schema_url(base: str, schema: str) -> str:
    sep = "&" if "?" in base else "?"
    return f"{base}{sep}options={quote(f'-csearch_path={schema}')}"


@pytest.fixture(scope="session")
def _databases(tmp_path_factory):
    """backend name -> migrated database URL (created lazily)."""
    made: dict[str, str] = {}
    schemas: list[str] = []

    def get(kind: str) -> str:
        if kind in made:
            return made[kind]
        if kind == "sqlite":
            url = f"sqlite:///{tmp_path_factory.mktemp('db') / 'lab.sqlite'}"
        else:
            if not POSTGRES_URL:
                pytest.skip(NO_POSTGRES)
            schema = f"fardp_test_{uuid.uuid4().hex[:10]}"
            eng = make_engine(POSTGRES_URL)
            with eng.begin() as c:
                c.execute(text(f'CREATE SCHEMA "{schema}"'))
            eng.dispose()
            schemas.append(schema)
            url = postgres_schema_url(POSTGRES_URL, schema)
        upgrade(url)
        made[kind] = url
        return url

    yield get
    if schemas:
        eng = make_engine(POSTGRES_URL)
        with eng.begin() as c:
            for schema in schemas:
                c.execute(text(f'DROP SCHEMA IF EXISTS "{schema}" CASCADE'))
        eng.dispose()


def empty_tables(url: str) -> None:
    eng = make_engine(url)
    with eng.begin() as c:
        for table in reversed(Base.metadata.sorted_tables):
            c.execute(table.delete())
    eng.dispose()


@pytest.fixture(params=["sqlite", "postgres"])
def db_url(request, _databases):
    url = _databases(request.param)
    empty_tables(url)
    return url


@pytest.fixture
def sqlite_url(_databases):
    url = _databases("sqlite")
    empty_tables(url)
    return url
