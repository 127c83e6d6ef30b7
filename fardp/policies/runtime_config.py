"""Section ``runtime`` of an experiment config: how a trained policy runs, apart from how it was trained.

These settings reach a policy only through ``build_policy(method, run, cfg, **runtime)`` (the eval stage passes
the set ones), so ``runtime.tau=8`` on an eval-only job is the threshold its trials run with even after Stage 2
stored its own. A setting left at None keeps what the run decides: for τ the run's ``calibration.json``, else
Stage 2's ``stage2.tau``; for the mode ``eval.mode_policy``; for the step counts and threads the model's and
Stage 1's settings. A method takes only the options its registry entry declares (``MethodSpec.runtime``);
setting another is an error that names it.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Literal, Optional


@dataclass
class RuntimeConfig:
    tau: Optional[float] = None  # indicator threshold: sigma > tau -> high-frequency sampler
    mode_policy: Optional[Literal["adaptive", "l", "h"]] = None
    ddim_steps: Optional[int] = None  # DDIM steps of the low-frequency sampler
    h_steps: Optional[int] = None  # network calls per high-frequency control step (1 = distilled one-step)
    threads: Optional[int] = None  # torch intra-op threads at run time

    def options(self) -> dict:
        """The settings that are set, as ``build_policy`` keyword arguments."""
        return {k: v for k, v in asdict(self).items() if v is not None}
