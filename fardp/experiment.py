"""The experiment config: every section a job, checkpoint or trial stores verbatim.

Sections are owned by the code that reads them: ``sim``/``demos`` by ``fardp.sim``, ``data`` by the
window sampler, ``model`` by the FA-RDP network, ``stage1`` by its trainer. ``load_experiment``
resolves a preset name or YAML path plus ``key=value`` overrides; unknown keys fail naming the key.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from fardp.config import apply_overrides, from_dict, load_config, preset_path
from fardp.data.windows import DataConfig
from fardp.eval.config import EvalConfig
from fardp.policies.baselines import BaselinesConfig
from fardp.policies.fardp.config import FARDPConfig
from fardp.policies.runtime_config import RuntimeConfig
from fardp.sim.config import DemosConfig, SimConfig
from fardp.training.config import DistillConfig, IndicatorConfig, OptimConfig


@dataclass
class ExperimentConfig:
    sim: SimConfig = field(default_factory=SimConfig)
    demos: DemosConfig = field(default_factory=DemosConfig)
    data: DataConfig = field(default_factory=DataConfig)
    model: FARDPConfig = field(default_factory=FARDPConfig)
    stage1: OptimConfig = field(default_factory=OptimConfig)
    stage2: IndicatorConfig = field(default_factory=IndicatorConfig)
    stage3: DistillConfig = field(default_factory=DistillConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    baselines: BaselinesConfig = field(default_factory=BaselinesConfig)  # the paper's baselines (issue 7)
    runtime: RuntimeConfig = field(default_factory=RuntimeConfig)  # how the trained policy runs (build_policy)


def load_experiment(preset: str = "tiny", overrides=()) -> ExperimentConfig:
    return load_config(ExperimentConfig, preset_path(preset), overrides)


def load_for_spec(spec) -> ExperimentConfig:
    """The config of a :class:`fardp.pipeline.JobSpec`."""
    return load_experiment(spec.preset, spec.overrides)


def config_from_stored(stored: dict, overrides=()) -> ExperimentConfig:
    """A config stored with a checkpoint or a run (a dict), with ``key=value`` overrides applied."""
    return from_dict(ExperimentConfig, apply_overrides(stored, list(overrides)))


def checkpoint_config(path, overrides=()) -> ExperimentConfig:
    """The experiment config stored in a checkpoint, with overrides (Stages 2 and 3 of ``fardp train --from``)."""
    from fardp.rundir import load

    return config_from_stored(load(path)["config"], overrides)


def load_run_config(run_dir) -> ExperimentConfig:
    """The experiment config stored with a run's checkpoints (any method's, Stage 1 first)."""
    from fardp.rundir import RunDir

    return config_from_stored(RunDir(run_dir).stored_config())


def load_stage1(path, use_ema: bool = True):
    """(FA-RDP model, normalizer, experiment config, checkpoint dict) from a Stage 1 checkpoint."""
    from fardp.policies.weights import load_fardp_network

    model, nz, _, ck = load_fardp_network(path, use_ema)
    return model, nz, config_from_stored(ck["config"]), ck


def write_run_config(cfg: ExperimentConfig, run_dir):
    """Write a command's or job's resolved config to ``RUN/config.yaml`` (atomically); returns its path."""
    from pathlib import Path

    import yaml

    from fardp.config import to_dict
    from fardp.rundir import CONFIG_FILE

    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    tmp = run_dir / f".{CONFIG_FILE}.tmp"
    tmp.write_text(yaml.safe_dump(to_dict(cfg), sort_keys=False))
    return tmp.replace(run_dir / CONFIG_FILE)
