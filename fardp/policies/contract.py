"""What a method's folder must provide, as the registry and its callers use it (checked for every registered
method by ``tests/test_method_contract.py``).

* the network (``MethodSpec.model``): a ``torch.nn.Module`` implementing :class:`MethodNetwork`. The shared
  trainer (``fardp.training.baseline``) builds it with ``build``, optimises ``compute_loss`` over the
  ``optimizer_groups`` and keeps an EMA of its parameters; the weights loader (``fardp.policies.weights``)
  rebuilds it with ``build`` from a checkpoint's config and ``model_kwargs`` and loads the state dict. An
  optional ``update_target()`` is called after every optimiser step (a consistency target network).
* the policy factory (``MethodSpec.policy``): :class:`PolicyFactory`, returning a
  :class:`fardp.interfaces.Policy`; it takes each run-time option the spec declares as a keyword.
* the config (``MethodSpec.config``, optional): a dataclass whose every field has a default, the section
  ``baselines.<name>`` (:mod:`fardp.policies.baselines`).
* each training stage (``MethodSpec.stages``): a module with ``run_stage(spec, workdir, hooks, cfg)``.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import torch

from fardp.interfaces import Policy


@runtime_checkable
class MethodNetwork(Protocol):
    @classmethod
    def build(cls, cfg: Any, lowdim_dim: int, n_cameras: int, teacher: Any = None) -> "MethodNetwork":
        """The network for an experiment config (its ``model`` / ``baselines.<name>`` sections) and the data's
        low-dim width and camera count; ``teacher``: a trained FA-RDP network for a method that distils one
        (None when a checkpoint is being loaded: the weights then come from its state dict)."""

    def compute_loss(self, batch: dict, generator: torch.Generator | None = None) -> tuple[torch.Tensor, dict]:
        """The training loss on a normalised batch and a dict of floats to log (``loss`` among them)."""

    def optimizer_groups(self, weight_decay: float) -> list[dict]:
        """AdamW parameter groups (which parameters decay)."""


class PolicyFactory(Protocol):
    def __call__(self, run_dir: str | Path, cfg: Any = None, seed: int = 0, **runtime: Any) -> Policy:
        """The runtime policy of a trained run (``cfg``: the run's resolved config, None: the stored one)."""
