"""FA-RDP's entry in the method registry (its network's config is the experiment's ``model`` section, which
every Transformer method shares, so it has no ``baselines`` section of its own)."""
from fardp.policies.registry import FARDP_STAGE1, FARDP_STAGE3, MethodSpec

SPEC = MethodSpec(
    model="fardp.policies.fardp.model:FARDPModel", policy="fardp.policies.fardp.factory:policy_from_run",
    stages={"stage1": FARDP_STAGE1, "stage2": "fardp.training.stage2", "stage3": FARDP_STAGE3},
    label="FA-RDP (Ours)", short_label="FA-RDP",
    summary="FA-RDP: frequency-adaptive, indicator-switched, distilled high-frequency sampler",
    runtime=("mode_policy", "tau", "ddim_steps", "h_steps", "threads"),
    policy_files=("stage1/stage1.pt", "stage2/stage2.pt", "stage3/stage3.pt"),
)
