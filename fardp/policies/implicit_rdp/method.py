"""ImplicitRDP's entry in the method registry."""
from fardp.policies.registry import BASELINE_STAGE, MethodSpec

SPEC = MethodSpec(
    config="fardp.policies.implicit_rdp.config:ImplicitRDPConfig",
    model="fardp.policies.implicit_rdp.model:ImplicitRDPModel",
    policy="fardp.policies.implicit_rdp.model:policy_from_run", stages={"stage1": BASELINE_STAGE},
    label="ImplicitRDP", short_label="ImplicitRDP",
    summary="ImplicitRDP: fixed-frequency visual-force diffusion, DDIM at every control step",
)
