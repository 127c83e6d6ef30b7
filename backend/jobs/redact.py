"""What a job's failure says to whom. Admins read everything the worker stored (the traceback in ``error``, the
log with its paths); everyone else reads the failure's one-line summary and the log with every absolute server
path replaced by ``<path>``, so a job's error cannot be used to learn which files the server holds or how its
folders are laid out."""
from __future__ import annotations

import re

from backend.auth.models import ROLES

# An absolute POSIX path (``/srv/data/x.zarr``, ``~/x``): not after a word character, a dot, a colon or a slash
# (``1/2``, ``a/b``, ``http://host/x`` are left alone), up to whitespace, a quote or a bracket.
ABSOLUTE_PATH = re.compile(r"(?<![\w.:/~\\-])~?/[^\s'\"`()\[\]{}<>,;]+")


def redact(text: str | None) -> str | None:
    return None if text is None else ABSOLUTE_PATH.sub("<path>", text)


def summary(error: str | None) -> str | None:
    """A traceback's last line (``EpisodeError: ...``), redacted; no frames, no file names."""
    if not error:
        return error
    lines = [line for line in error.strip().splitlines() if line.strip()]
    return redact(lines[-1].strip()) if lines else ""


def sees_everything(user) -> bool:
    return ROLES.index(user.role) >= ROLES.index("admin")


def for_reader(job, user, model):
    """``model`` (JobOut or JobDetail) of ``job`` as ``user`` may read it."""
    out = model.model_validate(job)
    if sees_everything(user):
        return out
    update = {"message": redact(out.message), "error": summary(out.error)}
    if "log_tail" in model.model_fields:
        update["log_tail"] = redact(out.log_tail)
    return out.model_copy(update=update)
