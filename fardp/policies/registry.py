"""Method name -> (config class, policy class), imported lazily so that importing the registry is cheap.

Each entry is ``"module.path:ConfigClass"`` and ``"module.path:PolicyClass"``. Add a method by
adding its folder and one line here; no ``isinstance`` special cases elsewhere.
"""
from __future__ import annotations

import importlib

METHODS: dict[str, tuple[str, str]] = {
    "fardp": ("fardp.policies.fardp.config:FARDPConfig", "fardp.policies.fardp.model:FARDPModel"),
}


def _load(ref: str):
    mod, _, name = ref.partition(":")
    return getattr(importlib.import_module(mod), name)


def method_names() -> list[str]:
    return sorted(METHODS)


def get_method(name: str):
    """Return (config_cls, policy_cls) for a method name; unknown names raise KeyError with the known ones."""
    if name not in METHODS:
        raise KeyError(f"unknown method {name!r} (known: {', '.join(method_names())})")
    cfg_ref, pol_ref = METHODS[name]
    return _load(cfg_ref), _load(pol_ref)
