"""Helpers shared by the baselines that reuse the FA-RDP backbone (implicit_rdp, regression, meanflow,
consistency, hf_alone, hf_distilled): the Transformer is built from ``cfg.model`` so every method gets
the same network budget, and runtime control goes through FA-RDP's own consistent-inference policy
(:class:`FARDPPolicy` with a fixed mode), whose per-step call is the network's ``sample``."""
from __future__ import annotations

from fardp.interfaces import ACTION_H, ACTION_L, WRENCH_H, WRENCH_L
from fardp.rundir import as_rundir, method_checkpoint_name

CHUNK_KEYS = {"h": (ACTION_H, WRENCH_H), "l": (ACTION_L, WRENCH_L)}  # mode -> (action key, wrench key)


class AppendThenSample:
    """Mixin for networks with a sampler of their own (not FA-RDP's DDIM, which fuses the append of the new
    force tokens into its first network call): the runtime's ``sample_extending`` appends, then samples. Their
    samplers return the whole prefix whatever ``newest_only`` asks; the runtime reads its last action either way."""

    def sample_extending(self, ctx, fctx, wrench_new, a_K, mode: str, steps: int, newest_only: bool = False):
        fctx = self.extend_force(ctx, fctx, wrench_new, mode)
        return self.sample(fctx, a_K, mode, steps), fctx


def fixed_mode_policy(model, normalizer, cfg, mode: str, seed: int = 0, steps: int = 1, student=None):
    """FA-RDP's runtime (Alg. 1) pinned to one mode: per control step, ``steps`` calls of the network's
    sampler on the cached slow context and the prefix of the chunk's initial noise."""
    from fardp.policies.fardp.runtime import FARDPPolicy
    from fardp.policies.weights import runtime_threads

    kw = {"h_steps": steps} if mode == "h" else {"ddim_steps": steps}
    return FARDPPolicy(model, normalizer, cameras=cfg.data.cameras, student=student, mode_policy=mode, seed=seed,
                       threads=runtime_threads(cfg), **kw)


def load_run_model(run_dir, method: str, stage: str = "stage1"):
    """(network, normalizer, its NetworkConfig) of a run of a method trained by the shared network trainer."""
    from fardp.policies.weights import load_network

    model, nz, cfg, _ = load_network(as_rundir(run_dir).find(stage, method_checkpoint_name(method)))
    return model, nz, cfg
