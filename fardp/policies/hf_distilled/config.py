"""High-frequency distilled alone: the Stage 3 (MCD) student in mode h, no indicator switching."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass
class HFDistilledConfig:
    h_steps: int = 1  # one distilled call per control step
