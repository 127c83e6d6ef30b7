"""The method registry: method name -> its config section, network, runtime policy, training stages and
labels. A method is one folder: a package whose ``method.py`` holds ``SPEC = MethodSpec(...)``, found by
:func:`discover` in three places:

* the sub-packages of ``fardp.policies`` (the paper's methods);
* every package in a folder named by ``FARDP_METHOD_PATH`` (``os.pathsep``-separated; the folder is put on
  ``sys.path``): a method of a lab's own, with no edit of this repository;
* the ``fardp.methods`` entry points of installed distributions (name = the method, value = the module
  holding ``SPEC``), for a method shipped as a package of its own.

The folder's name is the method's name. References in a spec are ``"module.path:Name"``, imported lazily so
that importing the registry is cheap. ``config`` is the method's typed config dataclass, which becomes the
section ``baselines.<name>`` of every experiment config (:mod:`fardp.policies.baselines`); ``model`` is a
network class implementing :class:`fardp.policies.contract.MethodNetwork`; ``policy`` names a factory
``(run_dir, cfg, seed=0, **runtime) -> Policy`` building the runtime policy of a trained run, and ``runtime``
lists the run-time options (``fardp eval --mode/--tau``) that factory takes. ``stages`` maps the pipeline's
training stages (stage1, stage2, stage3) to the module that runs them (exposing ``run_stage(spec, workdir,
hooks, cfg)`` and ``cli_train(args, resolve)``); a training stage a method does not list is skipped.
``demos`` and ``eval`` are shared by every method. :func:`build_policy` is the one door the CLI, the
pipeline, the lab's worker, deploy and the benchmarks use; no ``if method == ...`` special cases elsewhere.
"""
from __future__ import annotations

import importlib
import importlib.metadata
import os
import pkgutil
import sys
from dataclasses import dataclass, field
from pathlib import Path

FARDP_STAGE1 = "fardp.training.stage1"
FARDP_STAGE3 = "fardp.training.stage3"
BASELINE_STAGE = "fardp.training.baseline"  # trains a baseline network with the shared loop
SPEC_MODULE = "method"  # the module of a method's folder that holds its SPEC
PATH_ENV = "FARDP_METHOD_PATH"
ENTRY_POINT_GROUP = "fardp.methods"
DEFAULT_METHOD = "fardp"  # the method a command, a job or the dashboard's form runs when none is named


@dataclass(frozen=True)
class MethodSpec:
    model: str  # the network class (fardp.policies.contract.MethodNetwork)
    policy: str  # factory (run_dir, cfg, seed) -> object with reset() / act(obs) -> PolicyStep
    stages: dict[str, str] = field(default_factory=dict)  # training stage -> module
    # the method's typed config dataclass: the section ``baselines.<name>`` of an experiment config; None: it
    # reads no section of its own (FA-RDP's network reads ``model``, which every Transformer method shares)
    config: str | None = None
    label: str = ""  # how a results table names it (default: its name)
    short_label: str = ""  # how a sentence names it (a verdict: "ImplicitRDP 40% vs FA-RDP 80%"; default: label)
    summary: str = ""  # one line on what it is (the lab's meta endpoint, `fardp methods`)
    runtime: tuple[str, ...] = ()  # run-time options the policy factory takes (e.g. mode_policy, tau)
    # another method's trained run this one is evaluated from (it trains nothing of its own)
    evaluates_run_of: str | None = None
    # another method whose Stage 1 network this one's Stage 1 is (a run may link that run's stage1/)
    stage1_of: str | None = None
    # the checkpoints (RUN-relative "<stage>/<file>") the policy factory loads: what `fardp export weights`
    # copies; empty = the network trainer's one file, "stage1/<method>.pt"
    policy_files: tuple[str, ...] = ()


METHODS: dict[str, MethodSpec] = {}


def _builtin_modules():
    import fardp.policies as package

    for info in pkgutil.iter_modules(package.__path__):
        if info.ispkg and (Path(info.module_finder.path) / info.name / f"{SPEC_MODULE}.py").is_file():
            yield info.name, f"fardp.policies.{info.name}.{SPEC_MODULE}"


def _plugin_modules():
    for folder in filter(None, os.environ.get(PATH_ENV, "").split(os.pathsep)):
        root = Path(folder).resolve()
        if not root.is_dir():
            raise ValueError(f"{PATH_ENV}: {folder!r} is not a folder")
        packages = sorted(p for p in root.iterdir() if (p / f"{SPEC_MODULE}.py").is_file())
        if packages and str(root) not in sys.path:
            sys.path.append(str(root))
        for p in packages:
            yield p.name, f"{p.name}.{SPEC_MODULE}"


def discover() -> None:
    """Register every method found (see the module's docstring); cheap to call again, e.g. after
    ``FARDP_METHOD_PATH`` changed. A name found twice with two different specs raises ValueError."""
    for name, module in [*_builtin_modules(), *_plugin_modules()]:
        register(name, importlib.import_module(module).SPEC)
    for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        loaded = ep.load()
        register(ep.name, loaded if isinstance(loaded, MethodSpec) else loaded.SPEC)


def _load(ref: str):
    mod, _, name = ref.partition(":")
    return getattr(importlib.import_module(mod), name)


def method_names() -> list[str]:
    return sorted(METHODS)


def get_spec(name: str) -> MethodSpec:
    if name not in METHODS:
        raise KeyError(f"unknown method {name!r} (known: {', '.join(method_names())})")
    return METHODS[name]


def network_class(name: str):
    """The network class of a method (unknown names raise KeyError with the known ones)."""
    return _load(get_spec(name).model)


def config_class(name: str):
    """The config dataclass of a method's ``baselines.<name>`` section, or None when it has none."""
    ref = get_spec(name).config
    return None if ref is None else _load(ref)


def label(name: str) -> str:
    """How a results table names a method (its name when it is not registered, e.g. an old record's)."""
    spec = METHODS.get(name)
    return (spec.label or name) if spec else name


def short_label(name: str) -> str:
    spec = METHODS.get(name)
    return (spec.short_label or spec.label or name) if spec else name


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


discover()
