"""Semantic checks of a job's ``key=value`` overrides, every error at once and each naming its key: the value
must parse, the key must exist and take that type (the typed config loader's own errors), and numbers must lie
in range (``eval.trials=-5``, ``stage1.lr=0``). The loader stops at the first error; here each override is
resolved on its own against the preset, so a form shows all of them in one answer.

``RANGES`` is the one table of what a submitted override may ask for. Besides the values that make no sense
(a negative count, a learning rate of 0), it bounds the ones that size the work a job does or the memory it
takes (trials, episodes, workers, threads, batch sizes, steps, model widths), so one request cannot queue a
job of a billion trials or a batch of a hundred million; ``docs/service.md`` lists it. The bounds sit far above
the paper preset's values. Integers are compared exactly (never as floats: 2^63 and 2^63 - 1 are the same
float), and every integer must fit 64 bits wherever no rule says more."""
from __future__ import annotations

import math
from dataclasses import dataclass
from fnmatch import fnmatchcase

from backend.bounds import INT64_MAX, INT64_MIN, MAX_EVAL_TRIALS
from fardp.config import ConfigError, apply_overrides, from_dict, load_yaml, merge, parse_override, to_dict
from fardp.experiment import ExperimentConfig, upgrade_overrides, upgrade_stored
from fardp.sim.physics_shift import MAX_PHYSICS_SHIFT
from fardp.vocabulary.runtime import TAU_ABOVE

INF = math.inf


@dataclass(frozen=True)
class Range:
    pattern: str  # a dotted key, fnmatch-style ("*.lr" matches stage1.lr and stage2.optim.lr)
    low: float = -INF
    high: float = INF
    low_open: bool = False  # low itself is refused (lr > 0)
    high_open: bool = False
    why: str = ""

    def check(self, value: int | float) -> str | None:
        too_low = value <= self.low if self.low_open else value < self.low
        too_high = value >= self.high if self.high_open else value > self.high
        if not (too_low or too_high):
            return None
        return f"must be {self.describe()}" + (f" ({self.why})" if self.why else "")

    def describe(self) -> str:
        lo = "" if self.low == -INF else f"{'>' if self.low_open else '>='} {_num(self.low)}"
        hi = "" if self.high == INF else f"{'<' if self.high_open else '<='} {_num(self.high)}"
        return " and ".join(x for x in (lo, hi) if x)


def _num(x) -> str:
    return f"{x:,}" if isinstance(x, int) else f"{x:g}"


SEED_MAX = INT64_MAX - MAX_EVAL_TRIALS  # a trial's seed is seed_start + i, and seeds are 64-bit
# The first matching rule decides. Counts are at least 0 or 1; rates, decays and fractions stay in their interval;
# what sizes a job's work or memory has a ceiling.
RANGES = (
    Range("eval.trials", 0, MAX_EVAL_TRIALS, why="the number of evaluation trials; a grid's cap too"),
    Range("eval.seed_start", 0, SEED_MAX, why="seeds are 64-bit and a job adds up to eval.trials to it"),
    Range("*.seed", 0, INT64_MAX, why="seeds are 64-bit"), Range("eval.latency_s", 0, 60),
    Range("eval.physics_shift", 0, MAX_PHYSICS_SHIFT, why="hidden parameters drawn up to this many range widths "
          "above their training range (docs/tasks.md)"),
    Range("demos.episodes", 1, 100_000, why="scripted demos to collect"),
    Range("demos.workers", 1, 64, why="processes collecting demos"),
    Range("demos.max_attempts_factor", 1, 100), Range("demos.lanes_per_layout", 1, 64),
    Range("*.threads", 1, 256, why="torch threads of one process"),
    Range("*.batch_size", 1, 65_536, why="examples per training step"),
    Range("*.warmup_steps", 0, 10_000_000), Range("*.ddim_steps", 1, 1_000), Range("*.h_steps", 1, 1_000),
    Range("*.grid_steps", 1, 1_000), Range("*.latent_steps", 1, 1_000),
    Range("model.diffusion.num_train_steps", 1, 10_000),
    Range("*.steps", 0, 10_000_000, why="optimiser steps of one stage"),
    Range("*.ckpt_every", 1), Range("*.log_every", 1), Range("*.lr", 0, low_open=True),
    Range("*.weight_decay", 0), Range("*.ema_decay", 0, 1), Range("*.target_ema", 0, 1), Range("*.grad_clip", 0),
    Range("*.tau", TAU_ABOVE, low_open=True, why="sigma = 1 + exp(s) is compared with it"),  # stage2, runtime
    Range("stage2.num_samples", 1, 1_024), Range("stage2.gamma", 0, low_open=True),
    Range("stage2.alpha", 0, low_open=True), Range("stage3.lambda_*", 0),
    Range("*.d_model", 1, 8_192), Range("*.n_layers", 1, 128), Range("*.n_heads", 1, 128),
    Range("model.ffn_mult", 1, 64), Range("model.image_token_grid", 1, 64),
    Range("model.dropout", 0, 1, high_open=True), Range("*.gru_hidden", 1, 8_192), Range("*.decoder_hidden", 1, 8_192),
    Range("model.diffusion.min_noise_std", 0), Range("model.timing.*", 0, 100_000),
    Range("data.*_fraction", 0, 1, high_open=True), Range("data.*_std", 0), Range("data.start_window_s", 0),
    Range("data.wrench_deadband", 0),
    Range("sim.episode_seconds", 0, 3_600, low_open=True), Range("sim.image_size", 8, 1_024), Range("sim.*_std", 0),
    Range("sim.wrench_bias_drift", 0), Range("sim.wrench_latency_s", 0), Range("sim.force_comp_lambda", 0),
)
ANY_INTEGER = Range("*", INT64_MIN, INT64_MAX, why="a 64-bit integer")  # where no rule above matches


def limits_markdown() -> str:
    """``RANGES`` as the Markdown table docs/service/security.md shows (a test keeps the two the same)."""
    rows = ["| override key | allowed | what it bounds |", "|---|---|---|"]
    rows += [f"| `{r.pattern}` | {r.describe() or 'any'} | {r.why} |" for r in RANGES]
    rows.append(f"| any other integer | {ANY_INTEGER.describe()} | {ANY_INTEGER.why} |")
    return "\n".join(rows)


def _numbers(key: str, value) -> list[tuple[str, int | float]]:
    """(dotted key, number) for a value or every number in a section set as a mapping."""
    if isinstance(value, dict):
        return [kv for k, v in value.items() for kv in _numbers(f"{key}.{k}", v)]
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return [(key, value)]
    return []


def range_error(key: str, value: int | float) -> str | None:
    if isinstance(value, float) and not math.isfinite(value):
        return "is not a finite number"
    rule = next((r for r in RANGES if fnmatchcase(key, r.pattern)), None)
    if rule is None and isinstance(value, int):
        rule = ANY_INTEGER
    return rule.check(value) if rule else None


def _shown(value) -> str:
    """A value as a message quotes it: a 5,000-digit number is cut, not echoed whole."""
    text = str(value) if not isinstance(value, int) or abs(value) < 10**30 else f"{str(value)[:12]}... " \
        f"({len(str(abs(value)))} digits)"
    return text if len(text) <= 60 else text[:57] + "..."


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
                    errors.append({"override": i, "key": k, "msg": f"{k}={_shown(text.split('=', 1)[1].strip())} "
                                   f"{msg}" if k == key else f"{k} = {_shown(v)} {msg}"})
    if not errors:  # each is fine alone; together they may still clash (a section and one of its keys)
        try:
            from_dict(ExperimentConfig, apply_overrides(base, upgrade_overrides(overrides)))
        except ConfigError as e:
            errors.append({"override": None, "key": "overrides", "msg": str(e)})
    return errors
