"""Which config presets a request may name: the names of ``configs/*.yaml``, or a ``.yaml`` file under
one of the folders an admin allows (``FARDP_PRESET_DIRS``, separated by ``os.pathsep``). Anything else
is refused without opening it, so a request can never make the server read (or echo) another file."""
from __future__ import annotations

import os
import re
from pathlib import Path

from backend.errors import AppError
from fardp.config import PRESET_DIR

NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_\-]{0,99}")


def preset_names() -> list[str]:
    return sorted(p.stem for p in PRESET_DIR.glob("*.yaml"))


def allowed_dirs(settings) -> list[Path]:
    return [Path(d).expanduser().resolve() for d in (settings.preset_dirs or "").split(os.pathsep) if d.strip()]


def check_preset(preset: str, settings, field: str = "preset") -> str:
    """``preset`` if it may be loaded, else a 422 that names the field and says what is allowed."""
    if not preset or not preset.strip():
        raise AppError(f"{field}: must not be empty (one of {', '.join(preset_names())})", 422, field)
    if NAME.fullmatch(preset):
        if (PRESET_DIR / f"{preset}.yaml").is_file():
            return preset
    else:
        dirs = allowed_dirs(settings)
        try:
            path = Path(preset).expanduser().resolve()
        except (OSError, RuntimeError, ValueError):
            path = None
        if (path is not None and dirs and path.suffix in (".yaml", ".yml")
                and any(path.is_relative_to(d) for d in dirs) and path.is_file()):
            if len(str(path)) > 200:  # what jobs.preset holds
                raise AppError(f"{field}: the preset's path is longer than 200 characters", 422, field)
            return str(path)
    where = (f" or a .yaml file under {', '.join(map(str, allowed_dirs(settings)))}"
             if allowed_dirs(settings) else " (an admin can allow preset folders with FARDP_PRESET_DIRS)")
    raise AppError(f"{field}: {preset[:200]!r} is not a known preset; use one of {', '.join(preset_names())}{where}",
                   422, field)
