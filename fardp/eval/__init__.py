"""Evaluation: latency-faithful rollouts and trial records.

``rollout`` is the simulator's closed loop (:mod:`fardp.sim.rollout`). There is deliberately no
``fardp/eval/rollout.py`` beside this name: importing such a submodule would replace the function
``fardp.eval.rollout`` by the module for every later ``from fardp.eval import rollout``."""
from fardp.sim.rollout import rollout

__all__ = ["rollout"]
