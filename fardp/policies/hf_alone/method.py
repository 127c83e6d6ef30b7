"""The high-frequency-alone variant's entry in the method registry: FA-RDP's Stage 1 network, evaluated from
FA-RDP's run."""
from fardp.policies.registry import FARDP_STAGE1, MethodSpec

SPEC = MethodSpec(
    config="fardp.policies.hf_alone.config:HFAloneConfig", model="fardp.policies.fardp.model:FARDPModel",
    policy="fardp.policies.hf_alone.model:policy_from_run", stages={"stage1": FARDP_STAGE1},
    label="High-frequency alone policy", short_label="HF alone",
    summary="High-frequency alone: the Stage 1 model in mode h, one undistilled step", evaluates_run_of="fardp",
    runtime=("h_steps",), policy_files=("stage1/stage1.pt",),
)
