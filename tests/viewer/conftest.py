import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "browser"))

from lab_dash_fixtures import _databases, chromium, dash, page, sqlite_url  # noqa: E402,F401 (fixtures)
