"""The high-frequency-distilled-alone variant's entry in the method registry: FA-RDP's Stage 3 student,
evaluated from FA-RDP's run."""
from fardp.policies.registry import FARDP_STAGE1, FARDP_STAGE3, MethodSpec

SPEC = MethodSpec(
    config="fardp.policies.hf_distilled.config:HFDistilledConfig", model="fardp.policies.fardp.model:FARDPModel",
    policy="fardp.policies.hf_distilled.model:policy_from_run", stages={"stage1": FARDP_STAGE1, "stage3": FARDP_STAGE3},
    label="High-frequency distilled alone policy", short_label="HF-distilled alone",
    summary="High-frequency distilled alone: the Stage 3 student, no indicator switching", evaluates_run_of="fardp",
    policy_files=("stage1/stage1.pt", "stage3/stage3.pt"),
)
