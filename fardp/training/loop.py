"""The optimisation loop shared by the training stages: AdamW, warm-up + cosine schedule, EMA,
gradient clipping, periodic atomic checkpoints (and one at the current step on a graceful stop), exact resume,
a progress bar and a metrics callback."""
from __future__ import annotations

import copy
import math
import random
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
import torch
import torch.nn as nn
from tqdm.auto import tqdm

from fardp import threads
from fardp.training.config import OptimConfig


class EMA:
    """theta_bar <- d * theta_bar + (1 - d) * theta, with d warmed up as min(decay, (1+n)/(10+n))."""

    def __init__(self, model: nn.Module, decay: float):
        self.model = copy.deepcopy(model).eval().requires_grad_(False)
        self.decay = decay
        self.updates = 0

    @torch.no_grad()
    def update(self, model: nn.Module) -> None:
        self.updates += 1
        d = min(self.decay, (1 + self.updates) / (10 + self.updates))
        for pe, p in zip(self.model.parameters(), model.parameters()):
            pe.mul_(d).add_(p.detach(), alpha=1 - d)
        for be, b in zip(self.model.buffers(), model.buffers()):
            be.copy_(b)

    def state_dict(self) -> dict:
        return {"model": self.model.state_dict(), "updates": self.updates}

    def load_state_dict(self, d: dict) -> None:
        self.model.load_state_dict(d["model"])
        self.updates = d["updates"]


def warmup_cosine(warmup: int, total: int) -> Callable[[int], float]:
    def f(step: int) -> float:
        if step < warmup:
            return (step + 1) / max(1, warmup)
        progress = (step - warmup) / max(1, total - warmup)
        return 0.5 * (1 + math.cos(math.pi * min(1.0, progress)))

    return f


@dataclass
class LoopState:
    model: nn.Module
    ema: EMA
    optimizer: torch.optim.Optimizer
    scheduler: torch.optim.lr_scheduler.LambdaLR
    np_rng: np.random.Generator
    torch_gen: torch.Generator
    step: int = 0

    def state_dict(self) -> dict:
        return {
            "model": self.model.state_dict(), "ema": self.ema.state_dict(), "optimizer": self.optimizer.state_dict(),
            "scheduler": self.scheduler.state_dict(), "step": self.step,
            "rng": {"numpy": self.np_rng.bit_generator.state, "torch": self.torch_gen.get_state(),
                    "python": random.getstate()},
        }

    def load_state_dict(self, d: dict) -> None:
        self.model.load_state_dict(d["model"])
        self.ema.load_state_dict(d["ema"])
        self.optimizer.load_state_dict(d["optimizer"])
        self.scheduler.load_state_dict(d["scheduler"])
        self.step = d["step"]
        self.np_rng.bit_generator.state = d["rng"]["numpy"]
        self.torch_gen.set_state(d["rng"]["torch"])
        random.setstate(d["rng"]["python"])


def make_state(model: nn.Module, cfg: OptimConfig, params: list | None = None) -> LoopState:
    torch.manual_seed(cfg.seed)
    groups = params if params is not None else model.optimizer_groups(cfg.weight_decay)
    opt = torch.optim.AdamW(groups, lr=cfg.lr, betas=(0.9, 0.95))
    sched = torch.optim.lr_scheduler.LambdaLR(opt, warmup_cosine(cfg.warmup_steps, cfg.steps))
    gen = torch.Generator().manual_seed(cfg.seed)
    return LoopState(model, EMA(model, cfg.ema_decay), opt, sched, np.random.default_rng(cfg.seed), gen)


class NonFiniteLoss(RuntimeError):
    """The loss was NaN or infinite (a diverged run, e.g. a far too large learning rate)."""


def run_loop(state: LoopState, cfg: OptimConfig, loss_fn: Callable[[LoopState], tuple[torch.Tensor, dict]],
             save_fn: Callable[[LoopState], None], on_metrics: Callable[[dict], None] = lambda m: None,
             check_cancel: Callable[[], None] = lambda: None, batch_size: int | None = None,
             desc: str = "train", show_progress: bool = True, stop_at: int | None = None) -> dict:
    """Optimise from ``state.step`` to ``cfg.steps`` (or ``stop_at``); returns the last metrics."""
    n_threads = threads.apply(cfg.threads)  # the config's threads, at most this process's share of the cores
    end = cfg.steps if stop_at is None else min(stop_at, cfg.steps)
    bs = batch_size or cfg.batch_size
    state.model.train()
    last: dict = {}
    t_last, n_last = time.perf_counter(), state.step
    bar = tqdm(total=end, initial=state.step, desc=desc, disable=not show_progress, dynamic_ncols=True, leave=False)
    saved_at = state.step  # a resumed state was loaded from a checkpoint of this step
    while state.step < end:
        try:
            check_cancel()
        except Exception as stop:
            # A stop to resume later (fardp.pipeline.Stopping: a worker's graceful shutdown) keeps the steps
            # done since the last periodic checkpoint; a plain cancel, or a job this worker lost, saves nothing.
            if getattr(stop, "keep_progress", False) and state.step > saved_at:
                save_fn(state)
            raise
        loss, info = loss_fn(state)
        if not bool(torch.isfinite(loss)):  # a diverged stage fails here, before a NaN step reaches the weights
            raise NonFiniteLoss(f"loss became non-finite at step {state.step + 1} ({float(loss)})")
        state.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        gn = torch.nn.utils.clip_grad_norm_(state.model.parameters(), cfg.grad_clip)
        state.optimizer.step()
        state.scheduler.step()
        state.ema.update(state.model)
        state.step += 1
        bar.update(1)
        if state.step % cfg.log_every == 0 or state.step == end:
            now = time.perf_counter()
            sps = (state.step - n_last) * bs / max(now - t_last, 1e-9)
            t_last, n_last = now, state.step
            last = {"step": state.step, **info, "grad_norm": float(gn), "lr": state.scheduler.get_last_lr()[0],
                    "samples_per_s": sps, "threads": n_threads}
            bar.set_postfix(loss=f"{info.get('loss', float('nan')):.4f}")
            on_metrics(last)
        if state.step % cfg.ckpt_every == 0 or state.step == end:
            save_fn(state)
            saved_at = state.step
    bar.close()
    return last
