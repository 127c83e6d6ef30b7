"""Stage 3 of a distilled baseline (Consistency Policy): distil the run's Stage 1 FA-RDP teacher
(``workdir/stage1/stage1.pt``) into ``workdir/stage3/<method>.pt`` with the Stage 3 optimiser settings."""
from __future__ import annotations

from pathlib import Path

from fardp.training.baseline import _train_stage, cli_train  # noqa: F401  (the CLI entry is shared)


def run_stage(spec, workdir: Path, hooks, cfg) -> dict:
    teacher = Path(workdir) / "stage1" / "stage1.pt"
    if not teacher.exists():
        raise FileNotFoundError(f"{spec.method} stage3 distils the Stage 1 teacher, but {teacher} does not exist")
    return _train_stage(spec, workdir, hooks, cfg, "stage3", lambda cfg: cfg.stage3.optim, teacher)
