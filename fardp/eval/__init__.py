"""Evaluation: latency-faithful rollouts and trial records."""
from fardp.sim.rollout import rollout

__all__ = ["rollout"]
