"""THE list of config keys that do not change what a run computes: the lab's config key leaves them out
(``backend.config_key``), and a committed re-test cell's override list is compared without its speed-only part.
A bare name matches that key at any depth (``stage1.optim.threads``), a dotted name that one path."""
from __future__ import annotations

# how fast, where or how verbosely a run goes: rows trained with different ones belong in one table
SPEED_ONLY_KEYS = (
    "threads",       # intra-op CPU threads of a training stage or a policy
    "workers",       # parallel demo-collection processes
    "device",        # cpu / cuda: where it runs, not what it computes
    "log_every",     # logging interval
    "ckpt_every",    # checkpoint interval
)
# the realisation, not the config: trials of one config under other seeds are replicates of one result
REPLICATE_KEYS = (
    "seed",
    "eval.seed_start",  # the evaluation's seed block
    "eval.trials",      # how many trials, not how each one runs
)
NON_BEHAVIOURAL_KEYS = SPEED_ONLY_KEYS + REPLICATE_KEYS
# settings added after trials were committed, at the value that runs exactly what ran before they existed: a config
# holding one at that value behaves as one without it (committed trials lack it), so the key leaves it out and the
# two pool; any other value is a config of its own
DEFAULTS_ADDED_LATER = {
    "eval.physics_shift": 0.0,  # hidden parameters in their training range
    "eval.weights": "float32",  # the run's own checkpoints
}


def matches(path: tuple[str, ...] | str, keys: tuple[str, ...]) -> bool:
    """Whether the config key at ``path`` (parts, or dotted) is one of ``keys``."""
    parts = tuple(path.split(".")) if isinstance(path, str) else path
    return parts[-1] in keys or ".".join(parts) in keys
