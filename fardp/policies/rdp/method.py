"""Reactive Diffusion Policy's entry in the method registry."""
from fardp.policies.registry import BASELINE_STAGE, MethodSpec

SPEC = MethodSpec(
    config="fardp.policies.rdp.config:RDPConfig", model="fardp.policies.rdp.model:RDPModel",
    policy="fardp.policies.rdp.runtime:policy_from_run", stages={"stage1": BASELINE_STAGE},
    label="RDP", short_label="RDP",
    summary="Reactive Diffusion Policy: slow latent diffusion + fast wrench-reactive decoder",
)
