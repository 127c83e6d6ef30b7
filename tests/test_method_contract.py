"""Every registered method implements the registry's contract (fardp.policies.contract): its network the
MethodNetwork protocol, its policy factory the run-time options it declares, its config section defaults, its
training stages a run_stage; and every method has a label for the tables."""
from __future__ import annotations

import dataclasses
import importlib
import inspect

import pytest
import torch

from fardp.policies import registry
from fardp.policies.contract import MethodNetwork

METHODS = registry.method_names()


def test_the_paper_methods_are_found_in_their_folders():
    assert {"fardp", "dp", "rdp", "implicit_rdp", "regression", "hf_alone", "hf_distilled", "meanflow",
            "consistency", "wrench_blind"} <= set(METHODS)


@pytest.mark.parametrize("name", METHODS)
def test_the_network_implements_the_protocol(name):
    cls = registry.network_class(name)
    assert issubclass(cls, torch.nn.Module) and issubclass(cls, MethodNetwork), cls
    inspect.signature(cls.build).bind("cfg", lowdim_dim=0, n_cameras=2, teacher=None)
    inspect.signature(cls.compute_loss).bind("self", {}, generator=None)
    inspect.signature(cls.optimizer_groups).bind("self", 0.0)


@pytest.mark.parametrize("name", METHODS)
def test_the_policy_factory_takes_the_declared_runtime_options(name):
    spec = registry.get_spec(name)
    factory = registry._load(spec.policy)
    options = {option: None for option in spec.runtime}
    inspect.signature(factory).bind("run", None, seed=0, **options)


@pytest.mark.parametrize("name", METHODS)
def test_the_config_section_and_the_stages(name):
    spec = registry.get_spec(name)
    cls = registry.config_class(name)
    if cls is not None:
        assert dataclasses.is_dataclass(cls)
        cls()  # every field has a default: a stored config without the section still loads
    assert spec.stages and set(spec.stages) <= {"stage1", "stage2", "stage3"}
    for module in spec.stages.values():
        assert callable(importlib.import_module(module).run_stage)
    for other in (spec.evaluates_run_of, spec.stage1_of):
        assert other is None or other in METHODS


@pytest.mark.parametrize("name", METHODS)
def test_every_method_has_labels(name):
    spec = registry.get_spec(name)
    assert spec.label and spec.short_label and spec.summary
    assert registry.label(name) == spec.label and registry.short_label(name) == spec.short_label


def test_a_method_without_the_contract_fails_the_check():
    class NoLoss(torch.nn.Module):
        @classmethod
        def build(cls, cfg, lowdim_dim, n_cameras, teacher=None):
            return cls()

        def optimizer_groups(self, weight_decay):
            return []

    assert not issubclass(NoLoss, MethodNetwork)


def test_no_method_is_a_special_case_outside_its_folder():
    """No ``method == "fardp"`` (or any registered name) outside the method folders: what differs between methods
    is in their specs, so a new method needs no edit of the code that serves them all."""
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    names = "|".join(re.escape(m) for m in METHODS)
    compare = re.compile(rf"""(==|!=)\s*["']({names})["']|["']({names})["']\s*(==|!=)""")
    folders = {root / "fardp" / "policies" / m for m in METHODS}
    hits = []
    for top in ("fardp", "backend", "benchmarks", "frontend"):
        for path in (root / top).rglob("*"):
            if path.suffix not in (".py", ".js") or any(f in path.parents for f in folders):
                continue
            for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
                if compare.search(line):
                    hits.append(f"{path.relative_to(root)}:{n}: {line.strip()}")
    assert not hits, "\n".join(hits)
