"""Simulation and demonstration configs (sections ``sim`` and ``demos`` of an experiment config)."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass
class SimConfig:
    cameras: bool = True  # render wrist + third-view RGB at 10 Hz
    image_size: int = 96
    lowdim: bool = True  # also observe object poses at 10 Hz ("lowdim"), for fast CPU experiments
    episode_seconds: float = 10.0
    wrench_noise_std: float = 0.2  # N (torque: a tenth of it, in Nm)
    wrench_bias_drift: float = 0.05  # N per sqrt(second) random walk
    wrench_latency_s: float = 0.01
    force_comp_lambda: float = 1e-4  # p_cmd = p_policy - lambda * f_ext (m/N)
    force_compensation: bool = True  # apply the correction in the 100 Hz command layer
    # stop at success; False lets a policy finish (e.g. retract) while the outcome stays decided
    end_on_success: bool = True


@dataclass
class DemosConfig:
    episodes: int = 60
    workers: int = 2
    seed: int = 0
    max_attempts_factor: float = 2.0  # give up after episodes * factor attempts (failed demos are not kept)
    # Demos per layout, each through a different lane (1: a new layout per demo, its lane at random). With one
    # demo per layout a network can learn "layout -> lane" instead of a four-mode distribution; 4 makes the
    # lane truly random given the observation (e.g. 60 demos = 15 layouts x 4 lanes).
    lanes_per_layout: int = 1
    # An episode dataset to use as the demos instead of simulating them (e.g. one from `fardp import lerobot`
    # or `fardp collect`); a path on the machine that runs the stage. Empty: the scripted demonstrator.
    dataset: str = ""

    def __post_init__(self):
        check_lanes_per_layout(self.lanes_per_layout)


def check_lanes_per_layout(lanes_per_layout: int, lane: str | None = None) -> None:
    """ValueError unless 1..4 lanes per layout, and a forced lane only with one (the config, the demo
    collector and ``fardp demos`` share this check)."""
    if not 1 <= lanes_per_layout <= 4:
        raise ValueError(f"demos.lanes_per_layout must be 1..4 (there are four lanes), got {lanes_per_layout}")
    if lane is not None and lanes_per_layout > 1:
        raise ValueError("a forced lane and lanes_per_layout > 1 exclude each other")
