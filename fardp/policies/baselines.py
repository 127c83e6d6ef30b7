"""Section ``baselines`` of an experiment config: one typed sub-config per baseline method, stored
verbatim with every checkpoint like every other section (override e.g. ``baselines.dp.ddim_steps=16``)."""
from __future__ import annotations

from dataclasses import dataclass, field

from fardp.policies.consistency.config import ConsistencyConfig
from fardp.policies.dp.config import DPConfig
from fardp.policies.hf_alone.config import HFAloneConfig
from fardp.policies.hf_distilled.config import HFDistilledConfig
from fardp.policies.implicit_rdp.config import ImplicitRDPConfig
from fardp.policies.meanflow.config import MeanFlowConfig
from fardp.policies.rdp.config import RDPConfig
from fardp.policies.regression.config import RegressionConfig
from fardp.policies.wrench_blind.config import WrenchBlindConfig


@dataclass
class BaselinesConfig:
    dp: DPConfig = field(default_factory=DPConfig)
    rdp: RDPConfig = field(default_factory=RDPConfig)
    implicit_rdp: ImplicitRDPConfig = field(default_factory=ImplicitRDPConfig)
    regression: RegressionConfig = field(default_factory=RegressionConfig)
    hf_alone: HFAloneConfig = field(default_factory=HFAloneConfig)
    hf_distilled: HFDistilledConfig = field(default_factory=HFDistilledConfig)
    meanflow: MeanFlowConfig = field(default_factory=MeanFlowConfig)
    consistency: ConsistencyConfig = field(default_factory=ConsistencyConfig)
    wrench_blind: WrenchBlindConfig = field(default_factory=WrenchBlindConfig)
