"""Diffusion Policy's entry in the method registry."""
from fardp.policies.registry import BASELINE_STAGE, MethodSpec

SPEC = MethodSpec(
    config="fardp.policies.dp.config:DPConfig", model="fardp.policies.dp.model:DPModel",
    policy="fardp.policies.dp.runtime:policy_from_run", stages={"stage1": BASELINE_STAGE},
    label="DP", short_label="DP", summary="Diffusion Policy: vision-only 1D-conv UNet, open-loop chunks",
)
