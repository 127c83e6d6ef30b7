"""Stage 2: train the multimodality indicator on a calibration split with the Stage 1 backbone frozen.

For each calibration example the frozen low-frequency sampler is drawn N = 8 times with different
initial noise; e = mean_m ||A_hat_m - A||^2 (the squared error per action element, averaged over the
chunk, in normalised action units). The head maps the frozen slow tokens to sigma and is trained with
gamma * e * sigma - alpha * log(sigma) (paper Eq. 5-6).
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import torch

from fardp.config import to_dict
from fardp.data.windows import ACTION_L, WRENCH_L, WindowDataset, build_windows, to_torch
from fardp.policies.fardp.indicator import IndicatorHead, indicator_loss
from fardp.policies.fardp.model import FARDPModel
from fardp.rundir import RunDir
from fardp import rundir
from fardp.training.loop import make_state, run_loop
from fardp.training.stage1 import load_frozen_stage1

CKPT_NAME = "stage2.pt"


@torch.no_grad()
def residuals_and_tokens(model, windows: WindowDataset, normalizer, num_samples: int, ddim_steps: int,
                         seed: int = 0, batch: int = 32) -> tuple[torch.Tensor, torch.Tensor]:
    """(e (N,), slow tokens (N, S, d)) for every window, from the frozen backbone."""
    g = torch.Generator().manual_seed(seed)
    es, toks = [], []
    H = model.cfg.timing.horizon_l
    for start in range(0, len(windows), batch):
        idx = np.arange(start, min(start + batch, len(windows)))
        b = to_torch(windows.batch(idx, normalizer))
        ctx = model.encode_slow(b)
        f = model.encode_force(ctx.repeat(num_samples), b[WRENCH_L].repeat_interleave(num_samples, 0), "l")
        noise = torch.randn(len(idx) * num_samples, H, model.cfg.action_dim, generator=g)
        a_hat = model.sample(f, noise, "l", ddim_steps).view(len(idx), num_samples, H, -1)
        es.append(((a_hat - b[ACTION_L][:, None]) ** 2).mean(dim=(2, 3)).mean(1))  # (B,)
        toks.append(ctx.tokens)
    return torch.cat(es), torch.cat(toks)


def effective_gamma(gamma: float, e: torch.Tensor, reference: str) -> float:
    """The gamma of the loss: as configured, or divided by the mean calibration error (see IndicatorConfig)."""
    if reference == "none":
        return float(gamma)
    if reference == "mean":
        return float(gamma) / max(float(e.mean()), 1e-12)
    raise ValueError(f"stage2.e_reference must be 'mean' or 'none', got {reference!r}")


class Stage2Trainer:
    """``cfg``: the run's resolved experiment config (the Stage 1 checkpoint gives only the frozen backbone)."""

    def __init__(self, cfg, stage1_ckpt: str | Path, data_path: str | Path, out_dir: str | Path,
                 show_progress: bool = True):
        self.stage1_ckpt = Path(stage1_ckpt)
        self.backbone, self.normalizer = load_frozen_stage1(stage1_ckpt)
        self.cfg = cfg
        self.out_dir, self.data_path, self.show_progress = Path(out_dir), Path(data_path), show_progress
        self.calib = build_windows(self.cfg, data_path, "calib")
        icfg = self.cfg.stage2
        torch.manual_seed(icfg.optim.seed)
        self.head = IndicatorHead(self.cfg.model.d_model, icfg.d_model, icfg.n_layers, icfg.n_heads)
        self.state = make_state(self.head, icfg.optim)
        self.ckpt_path = self.out_dir / CKPT_NAME

    def train(self, on_metrics=lambda m: None, check_cancel=lambda: None, on_checkpoint=lambda p: None) -> dict:
        icfg = self.cfg.stage2
        t0 = time.perf_counter()
        self.e, self.tokens = residuals_and_tokens(self.backbone, self.calib, self.normalizer, icfg.num_samples,
                                                   self.cfg.model.diffusion.ddim_steps, icfg.optim.seed)
        residual_s = time.perf_counter() - t0
        self.gamma_effective = effective_gamma(icfg.gamma, self.e, icfg.e_reference)

        def loss(state):
            idx = torch.from_numpy(state.np_rng.integers(0, len(self.e), icfg.optim.batch_size))
            s = self.head.logit(self.tokens[idx])
            l = indicator_loss(s, self.e[idx], self.gamma_effective, icfg.alpha)
            return l, {"loss": l.item(), "sigma_mean": float((1 + s.detach().exp()).mean())}

        last = run_loop(self.state, icfg.optim, loss, lambda st: on_checkpoint(self.save()), on_metrics, check_cancel,
                        desc="stage2", show_progress=self.show_progress)
        with torch.no_grad():
            sig = self.head.eval().sigma(self.tokens).numpy()
        self.summary = {"e_mean": float(self.e.mean()), "gamma_effective": self.gamma_effective,
                        "e_median": float(self.e.median()), "e_p90": float(self.e.quantile(0.9)),
                        "sigma_median": float(np.median(sig)), "calib_windows": len(self.e),
                        "calib_episodes": list(self.calib.episodes), "residual_s": residual_s, **last}
        self.save()
        return self.summary

    def save(self) -> Path:
        return rundir.save_atomic({
            "stage": "stage2", "method": FARDPModel.METHOD, "config": to_dict(self.cfg), "head": self.head.state_dict(),
            "state": self.state.state_dict(), "parent": str(self.stage1_ckpt), "parent_sha256": rundir.sha256(self.stage1_ckpt),
            "head_kwargs": {"d_backbone": self.cfg.model.d_model, "d_model": self.cfg.stage2.d_model,
                            "n_layers": self.cfg.stage2.n_layers, "n_heads": self.cfg.stage2.n_heads},
            "summary": getattr(self, "summary", {}),
        }, self.ckpt_path)


def run_stage(spec, workdir: Path, hooks, cfg) -> dict:
    workdir = Path(workdir)
    tr = Stage2Trainer(cfg, RunDir(workdir).find("stage1"), workdir / "demos" / "demos.zarr", workdir / "stage2",
                       show_progress=False)
    total = tr.cfg.stage2.optim.steps

    def metrics(m):
        hooks.on_metrics({"stage": "stage2", **m})
        hooks.on_progress(m["step"] / total, f"stage2 step {m['step']}/{total}")

    t0 = time.perf_counter()
    out = tr.train(metrics, hooks.check_cancel)
    hooks.on_checkpoint(tr.ckpt_path, {"stage": "stage2", "parent": str(tr.stage1_ckpt)})
    return {"checkpoint": str(tr.ckpt_path), **{k: v for k, v in out.items() if k != "calib_episodes"},
            "wall_s": time.perf_counter() - t0}  # kept in the stage's result, so a resumed pipeline still reports it


def cli_train(args, resolve) -> dict:
    """``fardp train stage2 --from STAGE1_CKPT``: the config is the Stage 1 checkpoint's plus the overrides."""
    if not args.from_ckpt:
        raise FileNotFoundError("stage2 needs --from STAGE1_CKPT")
    tr = Stage2Trainer(resolve(args.from_ckpt), args.from_ckpt, args.data, args.out, show_progress=not args.quiet)
    out = tr.train()
    return {"checkpoint": str(tr.ckpt_path), **{k: v for k, v in out.items() if k != "calib_episodes"}}
