"""The force-aware regression policy's entry in the method registry."""
from fardp.policies.registry import BASELINE_STAGE, MethodSpec

SPEC = MethodSpec(
    config="fardp.policies.regression.config:RegressionConfig",
    model="fardp.policies.regression.model:RegressionModel",
    policy="fardp.policies.regression.model:policy_from_run", stages={"stage1": BASELINE_STAGE},
    label="Regression Policy w/ Force", short_label="Regression",
    summary="Regression Policy w/ Force: the backbone with an MSE objective",
)
