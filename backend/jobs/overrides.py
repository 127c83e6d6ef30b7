"""Semantic checks of a job's ``key=value`` overrides, every error at once and each naming its key: the value
must parse, the key must exist and take that type (the typed config loader's own errors), and numbers must lie
in range (``eval.trials=-5``, ``stage1.lr=0``). The loader stops at the first error; here each override is
resolved on its own against the preset, so a form shows all of them in one answer."""
from __future__ import annotations

import math
from dataclasses import dataclass
from fnmatch import fnmatchcase

from fardp.config import ConfigError, apply_overrides, from_dict, load_yaml, merge, parse_override, to_dict
from fardp.experiment import ExperimentConfig, upgrade_overrides, upgrade_stored

INF = math.inf


@dataclass(frozen=True)
class Range:
    pattern: str  # a dotted key, fnmatch-style ("*.lr" matches stage1.lr and stage2.optim.lr)
    low: float = -INF
    high: float = INF
    low_open: bool = False  # low itself is refused (lr > 0)
    high_open: bool = False
    why: str = ""

    def check(self, value: float) -> str | None:
        too_low = value <= self.low if self.low_open else value < self.low
        too_high = value >= self.high if self.high_open else value > self.high
        if not (too_low or too_high):
            return None
        lo = "" if self.low == -INF else f"{'>' if self.low_open else '>='} {self.low:g}"
        hi = "" if self.high == INF else f"{'<' if self.high_open else '<='} {self.high:g}"
        return f"must be {' and '.join(x for x in (lo, hi) if x)}" + (f" ({self.why})" if self.why else "")


# The first matching rule decides. Counts are at least 0 or 1; rates, decays and fractions stay in their interval.
RANGES = (
    Range("eval.trials", 0, why="the number of evaluation trials"),
    Range("eval.seed_start", 0), Range("*.seed", 0), Range("eval.latency_s", 0),
    Range("demos.episodes", 1), Range("demos.workers", 1), Range("demos.max_attempts_factor", 1),
    Range("demos.lanes_per_layout", 1),
    Range("*.steps", 0), Range("*.warmup_steps", 0), Range("*.batch_size", 1), Range("*.threads", 1),
    Range("*.ckpt_every", 1), Range("*.log_every", 1), Range("*.lr", 0, low_open=True),
    Range("*.weight_decay", 0), Range("*.ema_decay", 0, 1), Range("*.target_ema", 0, 1), Range("*.grad_clip", 0),
    Range("stage2.tau", 0, low_open=True, why="sigma = 1 + exp(s) is compared with it"),
    Range("stage2.num_samples", 1), Range("stage2.gamma", 0, low_open=True), Range("stage2.alpha", 0, low_open=True),
    Range("stage3.lambda_*", 0),
    Range("model.d_model", 1), Range("model.n_layers", 1), Range("model.n_heads", 1), Range("model.ffn_mult", 1),
    Range("model.dropout", 0, 1, high_open=True), Range("model.gru_hidden", 1),
    Range("model.diffusion.num_train_steps", 1), Range("*.ddim_steps", 1), Range("model.diffusion.min_noise_std", 0),
    Range("model.timing.*", 0),
    Range("data.*_fraction", 0, 1, high_open=True), Range("data.*_std", 0), Range("data.start_window_s", 0),
    Range("data.wrench_deadband", 0),
    Range("sim.episode_seconds", 0, low_open=True), Range("sim.image_size", 8), Range("sim.*_std", 0),
    Range("sim.wrench_bias_drift", 0), Range("sim.wrench_latency_s", 0), Range("sim.force_comp_lambda", 0),
)


def _numbers(key: str, value) -> list[tuple[str, float]]:
    """(dotted key, number) for a value or every number in a section set as a mapping."""
    if isinstance(value, dict):
        return [kv for k, v in value.items() for kv in _numbers(f"{key}.{k}", v)]
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return [(key, float(value))]
    return []


def range_error(key: str, value: float) -> str | None:
    if not math.isfinite(value):
        return "is not a finite number"
    rule = next((r for r in RANGES if fnmatchcase(key, r.pattern)), None)
    return rule.check(value) if rule else None


def check(preset_file, overrides: list[str]) -> list[dict]:
    """Every problem of ``overrides`` on the preset at ``preset_file``: ``[{"override": i, "key", "msg"}]``."""
    # in today's keys, as load_experiment resolves them: an old key (stage1.lr) is checked, and named, as the
    # key it stands for (stage1.optim.lr); threads=N as each stage's threads
    base = merge(to_dict(ExperimentConfig()), upgrade_stored(load_yaml(preset_file)))
    errors = []
    for i, original in enumerate(overrides):
        for text in upgrade_overrides([original]):
            key = text.split("=", 1)[0].strip() or text
            try:
                key, value = parse_override(text)
                from_dict(ExperimentConfig, apply_overrides(base, [text]))
            except ConfigError as e:
                errors.append({"override": i, "key": key, "msg": str(e)})
                continue
            for k, v in _numbers(key, value):
                msg = range_error(k, v)
                if msg:
                    errors.append({"override": i, "key": k, "msg": f"{k}={text.split('=', 1)[1].strip()} {msg}"
                                   if k == key else f"{k} = {v:g} {msg}"})
    if not errors:  # each is fine alone; together they may still clash (a section and one of its keys)
        try:
            from_dict(ExperimentConfig, apply_overrides(base, upgrade_overrides(overrides)))
        except ConfigError as e:
            errors.append({"override": None, "key": "overrides", "msg": str(e)})
    return errors
