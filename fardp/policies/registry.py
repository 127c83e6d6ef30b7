"""Method name -> its config, network, runtime policy and training stages, imported lazily so that importing
the registry is cheap.

References are ``"module.path:Name"``. ``stages`` maps the pipeline's training stages (stage1, stage2,
stage3) to the module that runs them (exposing ``run_stage(spec, workdir, hooks, cfg)`` and
``cli_train(args, resolve)``: ``cfg`` is the run's config, resolved once by the pipeline or command);
a training stage a method does not list is skipped. ``demos`` and ``eval`` are shared by every method.
``policy`` names a factory ``(run_dir, cfg, seed=0, **runtime) -> Policy`` building the runtime policy of a
trained run; ``runtime`` lists the run-time options (``fardp eval --mode/--tau``) the factory takes.
:func:`build_policy` is the one door the CLI, the pipeline, the lab's worker, deploy and the benchmarks use.
Add a method by adding its folder and one entry here (or :func:`register` from the method's own package);
no ``if method == ...`` special cases elsewhere.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass, field

FARDP_STAGE1 = "fardp.training.stage1"
FARDP_STAGE3 = "fardp.training.stage3"
BASELINE_STAGE = "fardp.training.baseline"  # trains a baseline network with the shared loop


@dataclass(frozen=True)
class MethodSpec:
    config: str  # the method's typed config dataclass
    model: str  # the network: compute_loss(batch) -> (loss, info)
    policy: str  # factory (run_dir, cfg, seed) -> object with reset() / act(obs) -> PolicyStep
    stages: dict[str, str] = field(default_factory=dict)  # training stage -> module
    summary: str = ""
    runtime: tuple[str, ...] = ()  # run-time options the policy factory takes (e.g. mode_policy, tau)
    # another method's trained run this one is evaluated from (it trains nothing of its own)
    evaluates_run_of: str | None = None
    # another method whose Stage 1 network this one's Stage 1 is (a run may link that run's stage1/)
    stage1_of: str | None = None
    # the checkpoints (RUN-relative "<stage>/<file>") the policy factory loads: what `fardp export weights`
    # copies; empty = the network trainer's one file, "stage1/<method>.pt"
    policy_files: tuple[str, ...] = ()


METHODS: dict[str, MethodSpec] = {
    "fardp": MethodSpec(
        "fardp.policies.fardp.config:FARDPConfig", "fardp.policies.fardp.model:FARDPModel",
        "fardp.policies.fardp.factory:policy_from_run",
        {"stage1": FARDP_STAGE1, "stage2": "fardp.training.stage2", "stage3": FARDP_STAGE3},
        "FA-RDP: frequency-adaptive, indicator-switched, distilled high-frequency sampler",
        runtime=("mode_policy", "tau", "ddim_steps", "h_steps", "threads"),
        policy_files=("stage1/stage1.pt", "stage2/stage2.pt", "stage3/stage3.pt")),
    "dp": MethodSpec(
        "fardp.policies.dp.config:DPConfig", "fardp.policies.dp.model:DPModel",
        "fardp.policies.dp.runtime:policy_from_run", {"stage1": BASELINE_STAGE},
        "Diffusion Policy: vision-only 1D-conv UNet, open-loop chunks"),
    "rdp": MethodSpec(
        "fardp.policies.rdp.config:RDPConfig", "fardp.policies.rdp.model:RDPModel",
        "fardp.policies.rdp.runtime:policy_from_run", {"stage1": BASELINE_STAGE},
        "Reactive Diffusion Policy: slow latent diffusion + fast wrench-reactive decoder"),
    "implicit_rdp": MethodSpec(
        "fardp.policies.implicit_rdp.config:ImplicitRDPConfig", "fardp.policies.implicit_rdp.model:ImplicitRDPModel",
        "fardp.policies.implicit_rdp.model:policy_from_run", {"stage1": BASELINE_STAGE},
        "ImplicitRDP: fixed-frequency visual-force diffusion, DDIM at every control step"),
    "regression": MethodSpec(
        "fardp.policies.regression.config:RegressionConfig", "fardp.policies.regression.model:RegressionModel",
        "fardp.policies.regression.model:policy_from_run", {"stage1": BASELINE_STAGE},
        "Regression Policy w/ Force: the backbone with an MSE objective"),
    "hf_alone": MethodSpec(
        "fardp.policies.hf_alone.config:HFAloneConfig", "fardp.policies.fardp.model:FARDPModel",
        "fardp.policies.hf_alone.model:policy_from_run", {"stage1": FARDP_STAGE1},
        "High-frequency alone: the Stage 1 model in mode h, one undistilled step", evaluates_run_of="fardp",
        runtime=("h_steps",), policy_files=("stage1/stage1.pt",)),
    "hf_distilled": MethodSpec(
        "fardp.policies.hf_distilled.config:HFDistilledConfig", "fardp.policies.fardp.model:FARDPModel",
        "fardp.policies.hf_distilled.model:policy_from_run", {"stage1": FARDP_STAGE1, "stage3": FARDP_STAGE3},
        "High-frequency distilled alone: the Stage 3 student, no indicator switching", evaluates_run_of="fardp",
        policy_files=("stage1/stage1.pt", "stage3/stage3.pt")),
    "meanflow": MethodSpec(
        "fardp.policies.meanflow.config:MeanFlowConfig", "fardp.policies.meanflow.model:MeanFlowModel",
        "fardp.policies.meanflow.model:policy_from_run", {"stage1": BASELINE_STAGE},
        "MeanFlow Policy: one step on a learned mean velocity field"),
    "consistency": MethodSpec(
        "fardp.policies.consistency.config:ConsistencyConfig", "fardp.policies.consistency.model:ConsistencyModel",
        "fardp.policies.consistency.model:policy_from_run",
        {"stage1": FARDP_STAGE1, "stage3": "fardp.training.baseline_distill"},
        "Consistency Policy: consistency distillation of the Stage 1 teacher (EDM preconditioning), one step",
        stage1_of="fardp", policy_files=("stage3/consistency.pt",)),
    "wrench_blind": MethodSpec(
        "fardp.policies.wrench_blind.config:WrenchBlindConfig", "fardp.policies.wrench_blind.model:WrenchBlindModel",
        "fardp.policies.wrench_blind.model:policy_from_run", {"stage1": BASELINE_STAGE},
        "Ablation: ImplicitRDP with the wrench input zeroed in training and at run time"),
}


def _load(ref: str):
    mod, _, name = ref.partition(":")
    return getattr(importlib.import_module(mod), name)


def method_names() -> list[str]:
    return sorted(METHODS)


def get_spec(name: str) -> MethodSpec:
    if name not in METHODS:
        raise KeyError(f"unknown method {name!r} (known: {', '.join(method_names())})")
    return METHODS[name]


def get_method(name: str):
    """Return (config_cls, model_cls) for a method name; unknown names raise KeyError with the known ones."""
    spec = get_spec(name)
    return _load(spec.config), _load(spec.model)


def stage_module(name: str, stage: str) -> str | None:
    """The module that runs a training stage of a method, or None when the stage does not apply."""
    return get_spec(name).stages.get(stage)


def register(name: str, spec: MethodSpec) -> None:
    """Add a method from its own package (a plug-in, a test): the same doors then serve it."""
    if name in METHODS and METHODS[name] != spec:
        raise ValueError(f"method {name!r} is already registered")
    METHODS[name] = spec


def policy_files(name: str) -> tuple[str, ...]:
    """The checkpoints ("<stage>/<file>", relative to the run folder) a method's policy loads."""
    return get_spec(name).policy_files or (f"stage1/{name}.pt",)


def runtime_options(name: str) -> tuple[str, ...]:
    return get_spec(name).runtime


def build_policy(name: str, run_dir, cfg=None, seed: int = 0, **runtime):
    """The runtime policy (reset / act) of a trained run of a method. ``cfg``: the run's resolved config;
    ``runtime``: run-time options the method declares (None = not set: the run decides)."""
    return _load(get_spec(name).policy)(run_dir, cfg, seed=seed, **check_runtime(name, runtime))


def check_runtime(name: str, runtime: dict) -> dict:
    """The run-time options a method takes, from ``runtime``; a set option (not None) it does not declare
    raises ValueError naming it."""
    spec = get_spec(name)
    unknown = sorted(k for k, v in runtime.items() if v is not None and k not in spec.runtime)
    if unknown:
        raise ValueError(f"method {name!r} has no run-time option {unknown[0]!r} "
                         f"(its options: {', '.join(spec.runtime) or 'none'})")
    return {k: v for k, v in runtime.items() if k in spec.runtime}
