"""The experiment config: every section a job, checkpoint or trial stores verbatim.

Sections are owned by the code that reads them: ``sim``/``demos`` by ``fardp.sim``, ``data`` by the
window sampler, ``model`` by the FA-RDP network, ``stage1`` by its trainer. ``load_experiment``
resolves a preset name or YAML path plus ``key=value`` overrides; unknown keys fail naming the key.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from fardp.config import load_config, preset_path
from fardp.data.windows import DataConfig
from fardp.eval.config import EvalConfig
from fardp.policies.baselines import BaselinesConfig
from fardp.policies.fardp.config import FARDPConfig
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


def load_experiment(preset: str = "tiny", overrides=()) -> ExperimentConfig:
    return load_config(ExperimentConfig, preset_path(preset), overrides)


def load_for_spec(spec) -> ExperimentConfig:
    """The config of a :class:`fardp.pipeline.JobSpec`."""
    return load_experiment(spec.preset, spec.overrides)
