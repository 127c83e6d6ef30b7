"""The experiment config: every section a job, checkpoint or trial stores verbatim.

Sections are owned by the code that reads them: ``sim``/``demos`` by ``fardp.sim``, ``data`` by the
window sampler, ``model`` by the FA-RDP network, ``stage1`` by its trainer, ``runtime`` by the policies.
``load_experiment`` resolves a preset name or YAML path plus ``key=value`` overrides; unknown keys fail naming
the key. Every training stage keeps its optimiser under ``<stage>.optim``; ``threads=N`` sets all three stages'
threads at once. Configs, checkpoints and results written before that (Stage 1's optimiser at ``stage1.*``)
load through :func:`upgrade_stored` / :func:`upgrade_overrides`.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass, field, fields

from fardp.config import apply_overrides, from_dict, load_yaml, merge, preset_path, to_dict
from fardp.data.windows import DataConfig
from fardp.eval.config import EvalConfig
from fardp.policies.baselines import BaselinesConfig
from fardp.policies.common.config import FARDPConfig
from fardp.policies.runtime_config import RuntimeConfig
from fardp.sim.config import DemosConfig, SimConfig
from fardp.training.config import DistillConfig, IndicatorConfig, OptimConfig, Stage1Config
from fardp.vocabulary.stages import TRAINING_STAGES


@dataclass
class ExperimentConfig:
    sim: SimConfig = field(default_factory=SimConfig)
    demos: DemosConfig = field(default_factory=DemosConfig)
    data: DataConfig = field(default_factory=DataConfig)
    model: FARDPConfig = field(default_factory=FARDPConfig)
    stage1: Stage1Config = field(default_factory=Stage1Config)
    stage2: IndicatorConfig = field(default_factory=IndicatorConfig)
    stage3: DistillConfig = field(default_factory=DistillConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    baselines: BaselinesConfig = field(default_factory=BaselinesConfig)  # the paper's baselines (issue 7)
    runtime: RuntimeConfig = field(default_factory=RuntimeConfig)  # how the trained policy runs (build_policy)


OPTIM_KEYS = frozenset(f.name for f in fields(OptimConfig))


def upgrade_stored(data: dict) -> dict:
    """A config mapping in today's keys: Stage 1's optimiser keys of older configs (``stage1.steps``) move to
    ``stage1.optim.*`` (a copy; today's configs come back unchanged)."""
    data = copy.deepcopy(data)
    s1 = data.get("stage1")
    if isinstance(s1, dict):
        old = {k: s1.pop(k) for k in list(s1) if k in OPTIM_KEYS}
        if old:
            s1["optim"] = merge(old, s1.get("optim") or {})
    return data


def upgrade_overrides(overrides) -> list[str]:
    """Overrides in today's keys: ``stage1.<optim key>=v`` -> ``stage1.optim.<key>=v``; ``threads=N`` -> every
    training stage's ``<stage>.optim.threads=N`` (the run-time policy takes Stage 1's unless runtime.threads)."""
    out = []
    for text in overrides:
        key, eq, value = text.partition("=")
        key = key.strip()
        parts = key.split(".")
        if eq and key == "threads":
            out += [f"{s}.optim.threads={value}" for s in TRAINING_STAGES]
        elif eq and len(parts) == 2 and parts[0] == "stage1" and parts[1] in OPTIM_KEYS:
            out.append(f"stage1.optim.{parts[1]}={value}")
        else:
            out.append(text)
    return out


def load_experiment(preset: str = "tiny", overrides=()) -> ExperimentConfig:
    data = merge(to_dict(ExperimentConfig()), upgrade_stored(load_yaml(preset_path(preset))))
    return from_dict(ExperimentConfig, apply_overrides(data, upgrade_overrides(overrides)))


def load_for_spec(spec) -> ExperimentConfig:
    """The config of a :class:`fardp.pipeline.JobSpec`."""
    return load_experiment(spec.preset, spec.overrides)


def config_from_stored(stored: dict, overrides=()) -> ExperimentConfig:
    """A config stored with a checkpoint or a run (a dict), with ``key=value`` overrides applied."""
    data = merge(to_dict(ExperimentConfig()), upgrade_stored(stored))  # sections added since default
    return from_dict(ExperimentConfig, apply_overrides(data, upgrade_overrides(overrides)))


def checkpoint_config(path, overrides=()) -> ExperimentConfig:
    """The experiment config stored in a checkpoint, with overrides (Stages 2 and 3 of ``fardp train --from``)."""
    from fardp.rundir import load

    return config_from_stored(load(path)["config"], overrides)


def load_run_config(run_dir) -> ExperimentConfig:
    """The run's config: ``RUN/config.yaml`` (every command and job writes it), else, for a folder written before
    that, the config stored with its checkpoints (any method's, Stage 1 first)."""
    from fardp.rundir import RunDir

    return config_from_stored(RunDir(run_dir).run_config())


def load_stage1(path, use_ema: bool = True):
    """(FA-RDP model, normalizer, experiment config, checkpoint dict) from a Stage 1 checkpoint."""
    from fardp.policies.weights import load_network

    model, nz, _, ck = load_network(path, use_ema)
    return model, nz, config_from_stored(ck["config"]), ck


def write_run_config(cfg: ExperimentConfig, run_dir):
    """Write a command's or job's resolved config to ``RUN/config.yaml`` (atomically); returns its path."""
    from pathlib import Path

    import yaml

    from fardp.rundir import CONFIG_FILE

    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    tmp = run_dir / f".{CONFIG_FILE}.tmp"
    tmp.write_text(yaml.safe_dump(to_dict(cfg), sort_keys=False))
    return tmp.replace(run_dir / CONFIG_FILE)
