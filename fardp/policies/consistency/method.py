"""Consistency Policy's entry in the method registry: it distils FA-RDP's Stage 1 network."""
from fardp.policies.registry import FARDP_STAGE1, MethodSpec

SPEC = MethodSpec(
    config="fardp.policies.consistency.config:ConsistencyConfig",
    model="fardp.policies.consistency.model:ConsistencyModel",
    policy="fardp.policies.consistency.model:policy_from_run",
    stages={"stage1": FARDP_STAGE1, "stage3": "fardp.training.baseline_distill"},
    label="Consistency Policy", short_label="Consistency",
    summary="Consistency Policy: consistency distillation of the Stage 1 teacher (EDM preconditioning), one step",
    stage1_of="fardp", policy_files=("stage3/consistency.pt",),
)
