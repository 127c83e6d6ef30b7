"""Finding the lab a CLI command works on: the same settings as ``fardp-lab up`` (``--data-dir``, else
``FARDP_DATA_DIR``, else ``./.lab``; ``FARDP_DATABASE_URL`` for another database), and a one-line answer naming
the folder (or database) looked in when no lab is there. Checking never creates anything: a command that reads
or imports into an existing lab must not leave a new ``.lab`` behind."""
from __future__ import annotations

import os
from pathlib import Path

from sqlalchemy import inspect
from sqlalchemy.engine import make_url
from sqlalchemy.exc import SQLAlchemyError

from backend.settings import Settings


class NoLab(Exception):
    """No lab where the settings point; the message says where that was and how to point elsewhere."""


def data_dir_source(cli_data_dir: str | None) -> str:
    """How the data folder was chosen, in the words a message uses."""
    if cli_data_dir:
        return "--data-dir"
    if os.environ.get("FARDP_DATA_DIR"):
        return "FARDP_DATA_DIR"
    return "the default ./.lab, as for fardp-lab up"


def _sqlite_file(url: str) -> Path | None:
    parsed = make_url(url)
    if not parsed.drivername.startswith("sqlite") or not parsed.database or parsed.database == ":memory:":
        return None
    return Path(parsed.database)


def check(settings: Settings, source: str) -> None:
    """Raise :class:`NoLab` unless a migrated lab database is where ``settings`` point."""
    url = settings.resolved_database_url
    shown = make_url(url).render_as_string(hide_password=True)
    elsewhere = "pass --data-dir DIR or set FARDP_DATA_DIR for the folder fardp-lab up was started with"
    sqlite_file = _sqlite_file(url)
    if sqlite_file is not None and not sqlite_file.exists():  # connecting would create the file
        raise NoLab(f"no lab in {settings.resolved_data_dir} (from {source}): it has no {sqlite_file.name}; "
                    f"{elsewhere}, or start one there with fardp-lab up")
    from backend.db import make_engine

    engine = make_engine(url)
    try:
        with engine.connect() as conn:
            migrated = inspect(conn).has_table("users")
    except SQLAlchemyError as e:
        raise NoLab(f"cannot open the lab database {shown} ({type(e).__name__}: "
                    f"{str(e.orig if hasattr(e, 'orig') else e).splitlines()[0]})") from None
    finally:
        engine.dispose()
    if not migrated:
        where = f"{settings.resolved_data_dir} (from {source})" if sqlite_file else shown
        raise NoLab(f"no lab in {where}: its database has no lab tables; run fardp-lab migrate (or up) there first")
