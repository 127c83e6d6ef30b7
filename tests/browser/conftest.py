from lab_dash_fixtures import _databases, chromium, dash, page, sqlite_url  # noqa: F401 (fixtures)
