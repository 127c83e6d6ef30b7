"""FA-RDP's consistent frequency-adaptive inference (paper Alg. 1), one ``reset()``/``act(obs)``
interface for the simulator and the real robot.

Slow tick (when the chunk's execution window, h_e steps = 1 s, has passed in sim/robot time): encode the slow observation once, compute sigma, select the mode
(h if sigma > tau), draw the initial noise A_K once; cache all of it. Control step i: refresh the force
tokens from the newest wrench samples, take the prefix of A_K up to the action to execute (index
now + l), run one distilled call (h) or DDIM with eta = 0 (l) on the cached slow context, and return
that newest action. Chunk indices follow the clock (the time elapsed since the chunk's first
observation), which equals Alg. 1's ``h_o + i + l`` when the loop keeps its rate.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import torch

from fardp.geometry import absolute_pose
from fardp.interfaces import GRID_HZ, PolicyStep
from fardp.policies.common.transformer import ForceContext, SlowContext
from fardp.policies.fardp.model import FARDPModel
from fardp.policies.common.obs_adapter import ObsAdapter
from fardp.policies.noise import trial_generator
from fardp.policies.runtime_config import run_tau
from fardp.rundir import as_rundir
from fardp.threads import threads_for
from fardp.vocabulary.runtime import DEFAULT_TAU

ModePolicy = Literal["adaptive", "l", "h"]


@dataclass
class Chunk:
    """Everything that stays fixed for one slow tick."""

    mode: str
    sigma: float
    t_start: float  # time of chunk index 0
    ref_pose: np.ndarray  # (7,) actions are relative to this TCP pose
    ctx: SlowContext  # slow tokens + per-layer K/V of the network that samples this chunk
    a_K: torch.Tensor  # (1, H, Da) initial noise, drawn once
    t_first: float = 0.0  # time of the chunk's first control step: the slow loop's clock starts here
    step: int = 0  # control steps done in this chunk (reported only: the clock, not this count, ends a chunk)
    fctx: ForceContext | None = None  # force tokens so far; causal, so each control step only appends new ones


class FARDPPolicy:
    def __init__(self, teacher: FARDPModel, normalizer, cameras=("rgb_wrist", "rgb_third"), indicator=None,
                 student: FARDPModel | None = None, tau: float = DEFAULT_TAU, mode_policy: ModePolicy = "adaptive",
                 ddim_steps: int | None = None, h_steps: int = 1, seed: int = 0, threads: int = 1):
        if mode_policy == "adaptive" and indicator is None:
            raise ValueError("adaptive mode selection needs the Stage 2 indicator")
        self.teacher, self.student, self.indicator = teacher.eval(), (student.eval() if student else None), indicator
        self.cfg = teacher.cfg
        self.tm = self.cfg.timing
        self.adapter = ObsAdapter(self.cfg, normalizer, tuple(cameras))
        self.nz = normalizer
        self.tau, self.mode_policy = tau, mode_policy
        self.ddim_steps = ddim_steps or self.cfg.diffusion.ddim_steps
        self.h_steps = h_steps  # 1 = one call at k = K (distilled); >1 = DDIM at every step (ImplicitRDP-style)
        self.seed, self.threads = seed, threads_for(threads)
        self.reset()

    # ----- construction from a run folder -----------------------------------------------------------
    @classmethod
    def from_run(cls, run: str | Path, **kwargs) -> "FARDPPolicy":
        """Load ``stage1/stage1.pt``, ``stage2/stage2.pt`` and ``stage3/stage3.pt`` (or flat files) from a run.
        Without ``tau`` the run's own (``fardp.policies.runtime_config.run_tau``)."""
        from fardp.policies.fardp.indicator import load_indicator
        from fardp.policies.weights import load_network

        rd = as_rundir(run)
        teacher, nz, cfg, _ = load_network(rd.find("stage1"))
        indicator, student = None, None
        if (p := rd.find_optional("stage2")) is not None:
            indicator, _ = load_indicator(p)
        if kwargs.get("tau") is None:  # not settled by the caller: what the run decides (calibration, Stage 2)
            kwargs["tau"] = run_tau(rd)
        if (p := rd.find_optional("stage3")) is not None:
            student, _, _, _ = load_network(p)
        if indicator is None:
            kwargs.setdefault("mode_policy", "h" if student is not None else "l")
        return cls(teacher, nz, cameras=cfg.data.cameras, indicator=indicator, student=student, **kwargs)

    # ----- the policy interface ---------------------------------------------------------------------
    def reset(self, seed: int | None = None) -> None:
        self.chunk: Chunk | None = None
        self.gen = trial_generator(self.seed, seed, getattr(self, "gen", None))
        self.ticks = 0

    @torch.no_grad()
    def act(self, obs: dict) -> PolicyStep:
        torch.set_num_threads(self.threads)
        t_call = time.perf_counter()
        t_now = float(obs["t"])
        slow_tick = self.chunk is None or self.tm.chunk_expired(self.chunk.mode, self.chunk.t_first, t_now)
        if slow_tick:
            self.chunk = self.start_chunk(obs)
            self.chunk.t_first = t_now
        c = self.chunk
        n = self.prefix_length(c, t_now)
        action = self.control_step(c, obs, n)
        c.step += 1
        target = absolute_pose(c.ref_pose, action)
        dt = self.tm.stride(c.mode) / GRID_HZ
        info = {"sigma": c.sigma, "mode": c.mode, "slow_tick": float(slow_tick), "chunk_index": float(n - 1),
                "inference_s": time.perf_counter() - t_call}
        return PolicyStep(target=target, hold=dt, info=info)

    # ----- Alg. 1, slow loop --------------------------------------------------------------------------
    def select_mode(self, sigma: float) -> str:
        if self.mode_policy != "adaptive":
            return self.mode_policy
        return "h" if sigma > self.tau else "l"

    def start_chunk(self, obs: dict) -> Chunk:
        batch, t0, ref = self.adapter.slow_batch(obs)
        ctx = self.teacher.encode_slow(batch)  # Z_slow
        sigma = float(self.indicator.sigma(ctx.tokens)[0]) if self.indicator is not None else float("nan")
        mode = self.select_mode(sigma)
        if mode == "h" and self.student is not None:
            ctx = self.student.encode_slow(batch)  # the distilled sampler has its own encoder weights
        H = self.tm.horizon(mode)
        a_K = torch.randn(1, H, self.cfg.action_dim, generator=self.gen)  # A_K, drawn once per chunk
        self.ticks += 1
        return Chunk(mode=mode, sigma=sigma, t_start=self.adapter.chunk_start(t0), ref_pose=ref, ctx=ctx, a_K=a_K)

    def prefix_length(self, c: Chunk, t_now: float) -> int:
        """Length of the A_K prefix: the chunk index of 'now' plus the latency steps, plus one."""
        dt = self.tm.stride(c.mode) / GRID_HZ
        now_idx = max(int(round((t_now - c.t_start) / dt)), self.tm.now_index(c.mode))
        return min(now_idx + self.tm.latency(c.mode) + 1, self.tm.horizon(c.mode))

    # ----- Alg. 1, fast loop --------------------------------------------------------------------------
    def network(self, mode: str) -> FARDPModel:
        return self.student if (mode == "h" and self.student is not None) else self.teacher

    def control_step(self, c: Chunk, obs: dict, n: int) -> np.ndarray:
        """One consistent denoising of the prefix of length n with the cached context; returns the newest action."""
        net = self.network(c.mode)
        steps = self.h_steps if c.mode == "h" else self.ddim_steps  # one call at K (distilled) or DDIM eta = 0
        a_pre = c.a_K[:, :n]
        if c.fctx is None or n > c.fctx.n_force:  # Z_fast: append the newest wrench samples' force tokens
            start = 0 if c.fctx is None else c.fctx.n_force
            wrench = self.adapter.wrench(obs, c.t_start, c.mode, n, start)
            # FA-RDP's DDIM fuses the append into its first call; baselines with their own sampler append first.
            # Only the newest action is executed, so the sampler's final call may compute that row alone.
            a_hat, c.fctx = net.sample_extending(c.ctx, c.fctx, wrench, a_pre, c.mode, steps, newest_only=True)
        else:
            a_hat = net.sample(c.fctx, a_pre, c.mode, steps)
        # unnormalised in numpy float32, the same two roundings as in torch, without converting the statistics
        return self.nz.unnormalize("action", a_hat[0, -1].numpy()).astype(np.float64)
