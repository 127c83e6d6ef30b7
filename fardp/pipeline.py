"""Staged pipeline: demos -> stage1 -> stage2 -> stage3 -> eval, the one entry point that the CLI
(``fardp pipeline``) and the lab's Celery workers call.

Each stage is a function ``run_stage(spec, workdir, hooks, cfg) -> dict`` living beside its code and imported
lazily from :data:`STAGES`. The experiment config is resolved here, once per command or job, written to
``workdir/config.yaml`` and handed to every stage (no stage resolves the preset again). A stage is idempotent: it writes its outputs atomically under
``workdir/<stage>/`` and finishes by writing ``workdir/<stage>/DONE.json``; a finished stage is not
redone, an interrupted one resumes from its last checkpoint.
"""
from __future__ import annotations

import importlib
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

from fardp.vocabulary.stages import STAGE_ORDER, TRAINING_STAGES  # noqa: F401  (re-exported: the pipeline's)
from fardp.vocabulary.tasks import DEFAULT_TASK

# stage name -> "module:function"; the modules are written by the parts that own them.
STAGES: dict[str, str] = {
    "demos": "fardp.rigs.demos:run_stage",
    "stage1": "fardp.training.stage1:run_stage",
    "stage2": "fardp.training.stage2:run_stage",
    "stage3": "fardp.training.stage3:run_stage",
    "eval": "fardp.eval.evaluate:run_stage",
}


# key -> (the stage that stores it, the key its evaluation reads instead): an evaluation that does not run that
# stage reads the run's stored value, so the override would be accepted and never read (stage2.tau on an
# eval-only job: its trials run with runtime.tau, else the run's calibration or Stage 2 checkpoint)
STORED_BY_STAGE: dict[str, tuple[str, str]] = {"stage2.tau": ("stage2", "runtime.tau")}


def unread_override(stages, overrides) -> tuple[str, str] | None:
    """(key, why) of the first override that a job running ``stages`` evaluates without reading, or None."""
    from fardp.experiment import upgrade_overrides

    if "eval" not in stages:
        return None
    for text in upgrade_overrides(overrides):
        key = text.split("=", 1)[0].strip()
        if key in STORED_BY_STAGE and STORED_BY_STAGE[key][0] not in stages:
            stage, instead = STORED_BY_STAGE[key]
            return key, (f"{key} is stored by {stage}, which this job does not run, so its evaluation would never "
                         f"read it: set {instead} for the value the evaluation runs with")
    return None


from fardp.interfaces import Cancelled  # noqa: E402,F401  (the stages below this layer raise it)

from fardp.rundir import CONFIG_FILE  # noqa: E402,F401  (the run's resolved experiment config)
from fardp.policies.registry import DEFAULT_METHOD  # noqa: E402


class Stopping(Cancelled):
    """Raised instead of :class:`Cancelled` when the stage is stopped to be resumed elsewhere (a worker's
    graceful shutdown, ``hooks.should_stop()``): the work done so far is wanted, so a training loop that
    sees ``keep_progress`` saves a checkpoint at its current step before it lets this through
    (``fardp.training.loop.run_loop``; it reads the attribute, as training sits below the pipeline)."""

    keep_progress = True


@dataclass
class JobSpec:
    task: str = DEFAULT_TASK
    method: str = DEFAULT_METHOD
    preset: str = "tiny"
    overrides: list[str] = field(default_factory=list)
    stages: list[str] = field(default_factory=lambda: list(STAGE_ORDER))
    seed: int = 0


def _noop(*_a, **_k):
    return None


@dataclass
class StageHooks:
    """Callbacks a stage reports through; the lab's worker writes them into the job row."""

    on_progress: Callable[[float, str], None] = _noop  # (fraction 0..1 of this stage, message)
    on_metrics: Callable[[dict], None] = _noop  # e.g. {step, loss, loss_l, loss_h, lr, samples_per_s}
    on_log: Callable[[str], None] = _noop
    on_checkpoint: Callable[[Path, dict], None] = _noop  # (file written atomically, {stage, parent, ...})
    on_trial: Callable[[Path], None] = _noop  # path of a saved TrialRecord json
    should_cancel: Callable[[], bool] = lambda: False
    should_stop: Callable[[], bool] = lambda: False  # when a cancel is a stop to resume later: see Stopping

    def check_cancel(self) -> None:
        if self.should_cancel():
            raise Stopping() if self.should_stop() else Cancelled()


def stage_done(workdir: Path, stage: str) -> dict | None:
    p = Path(workdir) / stage / "DONE.json"
    return json.loads(p.read_text()) if p.exists() else None


def mark_done(workdir: Path, stage: str, result: dict) -> None:
    d = Path(workdir) / stage
    d.mkdir(parents=True, exist_ok=True)
    tmp = d / ".DONE.json.tmp"
    tmp.write_text(json.dumps(result, default=str))
    tmp.replace(d / "DONE.json")


def resolve_run_config(spec: JobSpec, workdir: str | Path, stored: dict | None = None):
    """The experiment config of a job, written to ``workdir/config.yaml``: ``stored`` (the config resolved when
    the job was submitted, as the lab's job row keeps it: a preset edited since does not change what runs), else
    the spec's preset + overrides resolved now."""
    from fardp.experiment import config_from_stored, load_for_spec, write_run_config

    cfg = config_from_stored(stored) if stored else load_for_spec(spec)
    write_run_config(cfg, workdir)
    return cfg


def run_stage(stage: str, spec: JobSpec, workdir: str | Path, hooks: StageHooks | None = None, cfg=None) -> dict:
    """Run one stage unless it is already done; returns its result summary. ``cfg``: the run's resolved config
    (resolved from the spec, and written to ``workdir/config.yaml``, when not given)."""
    if stage not in STAGES:
        raise KeyError(f"unknown stage {stage!r} (stages: {', '.join(STAGE_ORDER)})")
    workdir = Path(workdir)
    hooks = hooks or StageHooks()
    done = stage_done(workdir, stage)
    if done is not None:
        hooks.on_log(f"{stage}: already done, skipping")
        return done
    cfg = resolve_run_config(spec, workdir) if cfg is None else cfg
    ref = demos_ref(cfg) if stage == "demos" else stage_ref(stage, spec.method)
    if ref is None:  # e.g. stage2 of a baseline: nothing to train, recorded as done so a job shows why
        result = {"skipped": True, "reason": f"method {spec.method!r} has no {stage}"}
        hooks.on_log(f"{stage}: skipped ({result['reason']})")
    else:
        mod, _, fn = ref.partition(":")
        result = getattr(importlib.import_module(mod), fn)(spec, workdir, hooks, cfg)
    mark_done(workdir, stage, result)
    return result


def stage_ref(stage: str, method: str) -> str | None:
    """``module:function`` running a stage for a method; None when a training stage does not apply to it.
    demos and eval are shared by every method; FA-RDP's training stages are those of :data:`STAGES`."""
    if stage not in TRAINING_STAGES:
        return STAGES[stage]
    from fardp.policies.registry import stage_module

    mod = stage_module(method, stage)
    return None if mod is None else f"{mod}:run_stage"


def demos_ref(cfg) -> str:
    """The demos stage: the simulator's scripted demonstrator, or a given dataset (config ``demos.dataset``)."""
    return "fardp.data.given_demos:run_stage" if cfg.demos.dataset else STAGES["demos"]


def run_pipeline(spec: JobSpec, workdir: str | Path, hooks: StageHooks | None = None) -> dict:
    cfg = resolve_run_config(spec, workdir)  # once, for every stage
    results = {}
    for stage in spec.stages:
        results[stage] = run_stage(stage, spec, workdir, hooks, cfg)
    return results


def spec_dict(spec: JobSpec) -> dict:
    return asdict(spec)
