"""The experiment config: every section a job, checkpoint or trial stores verbatim.

Sections are owned by the code that reads them (``sim``/``demos`` by ``fardp.sim``, model/training
sections by the policies and trainers). ``load_experiment(spec)`` resolves a preset name or YAML path
plus ``key=value`` overrides.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from fardp.config import load_config, preset_path
from fardp.sim.config import DemosConfig, SimConfig


@dataclass
class ExperimentConfig:
    sim: SimConfig = field(default_factory=SimConfig)
    demos: DemosConfig = field(default_factory=DemosConfig)


def load_experiment(preset: str = "tiny", overrides=()) -> ExperimentConfig:
    return load_config(ExperimentConfig, preset_path(preset), overrides)


def load_for_spec(spec) -> ExperimentConfig:
    """The config of a :class:`fardp.pipeline.JobSpec`."""
    return load_experiment(spec.preset, spec.overrides)
