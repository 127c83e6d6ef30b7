"""Loading a trained run's networks: every policy loads its own weights through the run folder
(:class:`fardp.rundir.RunDir`), never through the trainers that wrote them.

A checkpoint stores the whole resolved experiment config; a policy reads only the sections that build and
run its networks (:class:`NetworkConfig`): the policies' own (``model``, ``baselines``) and the data's
(cameras, normaliser settings). The training and evaluation sections belong to the layers above.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from fardp.config import from_dict
from fardp.data.windows import DataConfig, Normalizer
from fardp.policies.baselines import BaselinesConfig
from fardp.policies.common.config import FARDPConfig
from fardp.rundir import load

DEFAULT_THREADS = 2  # OptimConfig.threads' default, for a stored config without it


@dataclass
class NetworkConfig:
    """The sections of a stored experiment config that a network's ``build(cfg, ...)`` and its policy read."""

    model: FARDPConfig = field(default_factory=FARDPConfig)
    data: DataConfig = field(default_factory=DataConfig)
    baselines: BaselinesConfig = field(default_factory=BaselinesConfig)
    threads: int = DEFAULT_THREADS  # torch intra-op threads at run time (the run's stage1.optim.threads)


def runtime_threads(cfg) -> int:
    """The run-time intra-op threads of a NetworkConfig or of a whole experiment config (Stage 1's)."""
    return cfg.threads if isinstance(cfg, NetworkConfig) else cfg.stage1.optim.threads


def network_config(stored: dict) -> NetworkConfig:
    sections = {k: stored[k] for k in ("model", "data", "baselines") if k in stored}
    cfg = from_dict(NetworkConfig, sections)
    s1 = stored.get("stage1", {})  # stage1.optim.threads; stage1.threads in configs before issue 24
    cfg.threads = int(s1.get("optim", {}).get("threads", s1.get("threads", DEFAULT_THREADS)))
    return cfg


def _weights(ck: dict, use_ema: bool) -> dict:
    if not use_ema and "model" not in ck["state"]:  # an exported weights folder keeps the EMA only
        raise ValueError("this checkpoint holds only the EMA weights (an exported weights folder): use_ema=True")
    return ck["state"]["ema"]["model"] if use_ema else ck["state"]["model"]


def load_network(path: str | Path, use_ema: bool = True):
    """(network, normaliser or None, NetworkConfig, checkpoint dict) of any registered method's checkpoint
    (FA-RDP's Stage 1 or Stage 3 too), built by the method's ``Model.build(cfg, ...)`` (the method is the one
    the checkpoint names); the EMA of the weights by default."""
    from fardp.policies.registry import network_class

    ck = load(path)
    cfg = network_config(ck["config"])
    model_cls = network_class(ck["method"])
    model = model_cls.build(cfg, teacher=None, **ck["model_kwargs"])
    model.load_state_dict(_weights(ck, use_ema))
    nz = Normalizer.from_state_dict(ck["normalizer"]) if "normalizer" in ck else None
    return model.eval(), nz, cfg, ck
