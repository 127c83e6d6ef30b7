"""Section ``runtime`` of an experiment config: how a trained policy runs, apart from how it was trained, and
:func:`settle_runtime`, the one function that decides the options a policy runs with.

Each option a method declares (``MethodSpec.runtime``) is settled in one order: an explicit flag (``fardp eval
--tau``), else the run's ``runtime:`` config (``RUN/config.yaml``, e.g. ``runtime.tau=8`` on an eval-only job),
else, for τ, the run's ``calibration.json``, else the Stage 2 checkpoint's ``stage2.tau``, else
:data:`fardp.vocabulary.runtime.DEFAULT_TAU`. An option no source sets stays None (the policy keeps the
model's and Stage 1's settings; the mode then comes from ``eval.mode_policy``). ``fardp eval``, ``fardp
deploy``, ``fardp calibrate`` and the pipeline's (and so the lab's) eval stage all call it, and each records
the settled section in its trials' config, so that a trial's config says what ran and its config key follows.
Setting an option a method does not declare is an error that names it.
"""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass, replace
from typing import Literal, Optional

from fardp.vocabulary.runtime import CALIBRATION_FILE, DEFAULT_TAU, tau_problem


@dataclass
class RuntimeConfig:
    tau: Optional[float] = None  # indicator threshold: sigma > tau -> high-frequency sampler
    mode_policy: Optional[Literal["adaptive", "l", "h"]] = None
    ddim_steps: Optional[int] = None  # DDIM steps of the low-frequency sampler
    h_steps: Optional[int] = None  # network calls per high-frequency control step (1 = distilled one-step)
    threads: Optional[int] = None  # torch intra-op threads at run time

    def __post_init__(self):
        if self.tau is not None and (why := tau_problem(self.tau)):
            raise ValueError(f"runtime.tau {why}")

    def options(self) -> dict:
        """The settings that are set, as ``build_policy`` keyword arguments."""
        return {k: v for k, v in asdict(self).items() if v is not None}


def run_tau(run) -> float:
    """The τ a trained run decides by itself: its ``calibration.json``, else its Stage 2 checkpoint's
    ``stage2.tau``, else the default."""
    from fardp.rundir import as_rundir, load

    rd = as_rundir(run)
    if (rd.root / CALIBRATION_FILE).exists():  # written by `fardp calibrate --write`
        return float(json.loads((rd.root / CALIBRATION_FILE).read_text())["tau"])
    if (p := rd.find_optional("stage2")) is not None:
        return float(load(p)["config"]["stage2"]["tau"])
    return DEFAULT_TAU


def settle_runtime(method: str, run, cfg=None, flags: dict | None = None) -> RuntimeConfig:
    """The run-time options a trained run of ``method`` runs with (see the module docstring for the order).
    ``flags``: a command's explicit options (None = not given); ``cfg``: the run's config (its ``runtime``)."""
    from fardp.policies.registry import check_runtime, runtime_options

    configured = {} if cfg is None else cfg.runtime.options()
    given = {k: v for k, v in (flags or {}).items() if v is not None}
    settled = {**configured, **given}
    check_runtime(method, settled)  # an option the method does not take is an error, wherever it was set
    if "tau" in runtime_options(method) and "tau" not in settled:
        settled["tau"] = run_tau(run)
    return RuntimeConfig(**settled)


def with_runtime(cfg, runtime: RuntimeConfig):
    """A copy of ``cfg`` whose ``runtime`` section is the settled one: the config a trial records."""
    return replace(cfg, runtime=runtime)
