"""Evaluation: latency-faithful rollouts and trial records."""
from fardp.eval.rollout import rollout

__all__ = ["rollout"]
