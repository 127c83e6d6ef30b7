"""Closed-loop evaluation settings (section ``eval`` of an experiment config)."""
from __future__ import annotations

from dataclasses import dataclass

from fardp.seeds import DEVELOPMENT

WEIGHTS = ("float32", "float16")  # eval.weights
FLOAT16_FOLDER = "float16"  # where an eval under eval.weights=float16 exports the run's policy files (RUN/float16)


@dataclass
class EvalConfig:
    trials: int = 20
    seed_start: int = DEVELOPMENT.start  # the development block (fardp.seeds); demos use seeds below 10000
    # What a policy call is charged in sim time: "measured" (wall clock), "profile" (a draw per call from the
    # method's committed latency profile, seeded per trial: protocol v2, see docs/protocol.md), or seconds.
    latency: str | float = "measured"
    latency_s: float | None = None  # older configs' fixed latency in seconds; when set it wins over `latency`
    latency_profile: str = ""  # the profile file under eval.latency=profile ("": benchmarks/results/latency_profile.json)
    mode_policy: str = "adaptive"  # adaptive | l | h (h with a Stage 3 student = "high-frequency distilled alone")
    # Hidden parameters beyond their training range: each drawn in [hi, hi + physics_shift * (hi - lo)]
    # (fardp.sim.physics_shift); 0 is the training range, the draws every table so far ran on.
    physics_shift: float = 0.0
    # The weights the policy acts with: "float32", the run's checkpoints as trained; "float16", its policy files
    # as `fardp export weights` writes them (EMA parameters rounded to float16, buffers float32), evaluated from
    # that folder: the path the committed re-test's FA-RDP and ImplicitRDP cells ran (a campaign's float16_rows).
    weights: str = "float32"

    def __post_init__(self):
        from fardp.eval.latency import parse_latency

        try:
            parse_latency(self.latency)
        except ValueError as e:
            raise ValueError(f"eval.latency: {e}") from None
        from fardp.sim.physics_shift import physics_shift_problem

        if why := physics_shift_problem(self.physics_shift):
            raise ValueError(f"eval.physics_shift {why}")
        if self.weights not in WEIGHTS:
            raise ValueError(f"eval.weights must be one of {', '.join(WEIGHTS)}, got {self.weights!r}")
        if self.trials < 0:
            raise ValueError(f"eval.trials must be >= 0, got {self.trials}")

    def latency_spec(self):
        """The setting that ``fardp.eval.latency.latency_model`` turns into the rollout's latency model."""
        from fardp.eval.latency import parse_latency

        return float(self.latency_s) if self.latency_s is not None else parse_latency(self.latency)
