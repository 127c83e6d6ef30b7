"""MeanFlow Policy's entry in the method registry."""
from fardp.policies.registry import BASELINE_STAGE, MethodSpec

SPEC = MethodSpec(
    config="fardp.policies.meanflow.config:MeanFlowConfig", model="fardp.policies.meanflow.model:MeanFlowModel",
    policy="fardp.policies.meanflow.model:policy_from_run", stages={"stage1": BASELINE_STAGE},
    label="MeanFlow Policy", short_label="MeanFlow",
    summary="MeanFlow Policy: one step on a learned mean velocity field",
)
