"""The wrench-blind ablation's entry in the method registry."""
from fardp.policies.registry import BASELINE_STAGE, MethodSpec

SPEC = MethodSpec(
    config="fardp.policies.wrench_blind.config:WrenchBlindConfig",
    model="fardp.policies.wrench_blind.model:WrenchBlindModel",
    policy="fardp.policies.wrench_blind.model:policy_from_run", stages={"stage1": BASELINE_STAGE},
    label="ImplicitRDP, wrench-blind", short_label="wrench-blind",
    summary="Ablation: ImplicitRDP with the wrench input zeroed in training and at run time",
)
