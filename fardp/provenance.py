"""The commit of the code that ran: one answer for every record that names it (a lab stage's provenance, a
weights folder's manifest, the latency profile, a study's results).

``FARDP_COMMIT`` where it is set (an image built without ``.git``), else ``git rev-parse HEAD`` of the checkout
``fardp`` was imported from, with ``-dirty`` when its ``fardp`` or ``backend`` code has uncommitted changes (the
record then does not name code that anyone can check out); None outside a checkout."""
from __future__ import annotations

import os
import subprocess
from functools import lru_cache
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


@lru_cache(maxsize=1)
def code_commit() -> str | None:
    if os.environ.get("FARDP_COMMIT"):
        return os.environ["FARDP_COMMIT"]
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True, check=True,
                              timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", "fardp", "backend"],
                               cwd=REPO, capture_output=True, text=True, check=True, timeout=30).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return f"{head}-dirty" if dirty else head or None
