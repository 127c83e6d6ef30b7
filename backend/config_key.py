"""A config's key: a short hash of a resolved experiment config, the same for two runs that behave alike.

Results are grouped by it, so that trials made under different configs are never pooled silently (a job at
τ = 1.0 and one at τ = 3.5 are two results, not one). Keys that change how fast, where or how verbosely a run
goes, but not what it computes, are left out, so a rerun with more threads or another log interval keeps its
key. Seeds and the number of trials are left out too: trials of one config under other seeds are replicates of
one result and should pool (each trial keeps its own seed).

A lab notion, so it lives in the backend (below every domain that groups by it); nothing in ``fardp`` needs
it. The list of keys it leaves out is ``fardp.vocabulary.config_keys``, which the benchmarks read too.
"""
from __future__ import annotations

import hashlib
import json
import math

from fardp.vocabulary.config_keys import (DEFAULTS_ADDED_LATER, NON_BEHAVIOURAL_KEYS,  # THE lists (the lab's
                                          matches)  # grouping, its migrations)

KEY_LENGTH = 12  # hex digits: 48 bits, no collision in any lab's number of configs


def _ignored(path: tuple[str, ...]) -> bool:
    return matches(path, NON_BEHAVIOURAL_KEYS)


def behavioural(config: dict, _path: tuple[str, ...] = ()) -> dict:
    """``config`` without the keys of :data:`NON_BEHAVIOURAL_KEYS`."""
    out = {}
    for key, value in config.items():
        path = (*_path, str(key))
        if _ignored(path):
            continue
        dotted = ".".join(path)
        if dotted in DEFAULTS_ADDED_LATER and not isinstance(value, bool) and value == DEFAULTS_ADDED_LATER[dotted]:
            continue  # as a config from before the setting existed (0 and 0.0 alike; True is no 0.0)
        out[str(key)] = behavioural(value, path) if isinstance(value, dict) else value  # as JSON would
    return out


def config_key(config: dict | None) -> str | None:
    """The key of a resolved config (a nested dict of plain values); None for no config."""
    if not config:
        return None
    canonical = json.dumps(behavioural(config), sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(canonical.encode()).hexdigest()[:KEY_LENGTH]


def _number(value) -> float | None:
    # uploads are free-form JSON: anything but a finite number (a string, a list, 10**400) is no τ
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        try:
            number = float(value)
        except OverflowError:
            return None
        if math.isfinite(number):
            return number
    return None


def _section(config: dict | None, name: str) -> dict:
    section = (config or {}).get(name)
    return section if isinstance(section, dict) else {}


def tau_of(config: dict | None, info: dict | None = None) -> float | None:
    """FA-RDP's switching threshold τ a trial ran with: the one it recorded (``info.tau``), else its config's
    settled ``runtime.tau``, else (configs stored before the runtime section was settled) ``stage2.tau``."""
    for value in ((info or {}).get("tau"), _section(config, "runtime").get("tau"), _section(config, "stage2").get("tau")):
        if (tau := _number(value)) is not None:
            return tau
    return None


def ran_config(config: dict | None, info: dict | None = None) -> dict | None:
    """A trial's config as it ran: the τ the trial recorded (``info.tau``) stands in ``runtime.tau``. A trial
    made since the run-time options are settled records that τ there already; one made before may hold another
    (``runtime.tau`` unset, or set and ignored by ``fardp eval``), and its key then follows what ran."""
    tau = _number((info or {}).get("tau"))
    if not config or tau is None or _section(config, "runtime").get("tau") == tau:
        return config
    return {**config, "runtime": {**_section(config, "runtime"), "tau": tau}}


def trial_config_key(config: dict | None, info: dict | None = None) -> str | None:
    """The key of what a trial ran (:func:`ran_config`): trials pool by it."""
    return config_key(ran_config(config, info))


def train_seed_of(config: dict | None, info: dict | None = None) -> int | None:
    """The training seed of the network a trial ran: the one it recorded (``info.train_seed``), else its config's
    Stage 1 optimiser seed. The config key leaves seeds out (replicates of one config share a key), so results
    key cells by this too: two networks of one config are two replicates, never one cell silently."""
    stage1 = (config or {}).get("stage1")
    optim = stage1.get("optim") if isinstance(stage1, dict) else None
    for value in ((info or {}).get("train_seed"), optim.get("seed") if isinstance(optim, dict) else None):
        if isinstance(value, int) and not isinstance(value, bool) and -2**63 <= value < 2**63:
            return value
    return None


def row_of(method: str, info: dict | None = None) -> str:
    """The table row a trial belongs to: the row it recorded (``info.row``, e.g. the variant ``fardp_eq3`` of
    the method ``fardp``), else its method."""
    row = (info or {}).get("row")
    return row if isinstance(row, str) and 0 < len(row) <= 100 else method
