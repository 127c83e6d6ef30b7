"""Stage 3: manifold consistency distillation (MCD) of the high-frequency sampler (paper Eq. 7).

Student theta starts as a copy of Stage 1 and is trained in mode h only. For a demo chunk A and an
adjacent pair k > r of the grid G = {99, 79, 59, 39, 19, 0}:

    1. A_k  = sqrt(ab_k) A + sqrt(1 - ab_k) eps                       (Eq. 1)
    2. A_r  = one DDIM (eta = 0) transition of the frozen teacher from A_k
    3. loss = l_MCD ||A_theta(A_k, k) - sg[A_theta_bar(A_r, r)]||^2 + l_SRL ||A_theta(A_k, k) - A||^2

theta_bar is an EMA of theta. The pair (99, 79) is part of the grid, so the one-step call at k = K is
trained directly; the SRL term keeps it on the demonstrated actions.
"""
from __future__ import annotations

import copy
import time
from pathlib import Path

import torch
import torch.nn.functional as F

from fardp.config import to_dict
from fardp.data.windows import ACTION_H, WRENCH_H, build_windows, to_torch
from fardp.policies.fardp.model import FARDPModel
from fardp.policies.weights import load_network
from fardp.rundir import RunDir
from fardp import rundir
from fardp.training.loop import make_state, run_loop
from fardp.training.stage1 import load_frozen_stage1

CKPT_NAME = "stage3.pt"


class Stage3Trainer:
    """``cfg``: the run's resolved experiment config (the Stage 1 checkpoint gives only the frozen teacher)."""

    def __init__(self, cfg, stage1_ckpt: str | Path, data_path: str | Path, out_dir: str | Path,
                 show_progress: bool = True):
        self.stage1_ckpt = Path(stage1_ckpt)
        self.teacher, self.normalizer = load_frozen_stage1(stage1_ckpt)
        self.cfg = cfg
        self.dcfg = self.cfg.stage3
        grid = list(self.dcfg.grid)
        if grid != sorted(grid, reverse=True) or len(grid) < 2:
            raise ValueError(f"stage3.grid must be descending with >= 2 timesteps, got {grid}")
        self.pairs = torch.tensor(list(zip(grid[:-1], grid[1:])))  # (P, 2) adjacent (k, r)
        self.windows = build_windows(self.cfg, data_path, "train")
        self.student = copy.deepcopy(self.teacher).train().requires_grad_(True)
        self.target = copy.deepcopy(self.teacher).eval()  # theta_bar
        self.state = make_state(self.student, self.dcfg.optim)
        self.out_dir, self.show_progress = Path(out_dir), show_progress
        self.ckpt_path = self.out_dir / CKPT_NAME
        if self.ckpt_path.exists():
            ck3 = rundir.load(self.ckpt_path)
            self.state.load_state_dict(ck3["state"])
            self.target.load_state_dict(ck3["target"])

    def loss(self, state):
        s = self.teacher.schedule
        b = to_torch(self.windows.training_batch(state.np_rng, self.dcfg.optim.batch_size, self.normalizer))
        A = b[ACTION_H]
        B = A.shape[0]
        pair = self.pairs[torch.randint(0, len(self.pairs), (B,), generator=state.torch_gen)]
        k, r = pair[:, 0], pair[:, 1]
        a_k = s.add_noise(A, torch.randn(A.shape, generator=state.torch_gen), k)  # 1.
        with torch.no_grad():
            t_ctx = self.teacher.encode_force(self.teacher.encode_slow(b), b[WRENCH_H], "h")
            x_t = self.teacher.denoise(t_ctx, a_k, k, "h")
            ab_r = s.alpha_bar[r].view(-1, 1, 1)
            a_r = ab_r.sqrt() * x_t + (1 - ab_r).sqrt() * s.eps_from_x(a_k, x_t, k)  # 2. DDIM k -> r
            g_ctx = self.target.encode_force(self.target.encode_slow(b), b[WRENCH_H], "h")
            y = self.target.denoise(g_ctx, a_r, r, "h")  # sg[A_theta_bar(A_r, r)]
        st_ctx = self.student.encode_force(self.student.encode_slow(b), b[WRENCH_H], "h")
        x_s = self.student.denoise(st_ctx, a_k, k, "h")
        l_mcd, l_srl = F.mse_loss(x_s, y), F.mse_loss(x_s, A)
        loss = self.dcfg.lambda_mcd * l_mcd + self.dcfg.lambda_srl * l_srl  # 3.
        return loss, {"loss": loss.item(), "loss_mcd": l_mcd.item(), "loss_srl": l_srl.item()}

    @torch.no_grad()
    def update_target(self):
        d = self.dcfg.target_ema
        for pt, ps in zip(self.target.parameters(), self.student.parameters()):
            pt.mul_(d).add_(ps.detach(), alpha=1 - d)

    def train(self, on_metrics=lambda m: None, check_cancel=lambda: None, on_checkpoint=lambda p: None,
              stop_at: int | None = None) -> dict:
        def loss_and_target(state):
            if state.step > 0:
                self.update_target()  # theta_bar follows theta after every optimiser step
            return self.loss(state)

        return run_loop(self.state, self.dcfg.optim, loss_and_target, lambda st: on_checkpoint(self.save()),
                        on_metrics, check_cancel, desc="stage3", show_progress=self.show_progress, stop_at=stop_at)

    def save(self) -> Path:
        return rundir.save_atomic({
            "stage": "stage3", "method": FARDPModel.METHOD, "config": to_dict(self.cfg), "state": self.state.state_dict(),
            "target": self.target.state_dict(), "model_kwargs": {"lowdim_dim": self.teacher.lowdim_dim,
                                                                 "n_cameras": self.teacher.n_cameras},
            "normalizer": self.normalizer.state_dict(), "parent": str(self.stage1_ckpt),
            "parent_sha256": rundir.sha256(self.stage1_ckpt),
        }, self.ckpt_path)


def load_student(path: str | Path, use_ema: bool = True):
    """The distilled high-frequency model (the EMA of the student's weights by default): the policy's loader."""
    model, _, _, ck = load_network(path, use_ema)
    return model, ck


def run_stage(spec, workdir: Path, hooks, cfg) -> dict:
    workdir = Path(workdir)
    t0 = time.perf_counter()
    tr = Stage3Trainer(cfg, RunDir(workdir).find("stage1"), workdir / "demos" / "demos.zarr", workdir / "stage3",
                       show_progress=False)
    total = tr.dcfg.optim.steps

    def metrics(m):
        hooks.on_metrics({"stage": "stage3", **m})
        hooks.on_progress(m["step"] / total, f"stage3 step {m['step']}/{total} loss {m['loss']:.4f}")

    last = tr.train(metrics, hooks.check_cancel,
                    lambda p: hooks.on_checkpoint(p, {"stage": "stage3", "parent": str(tr.stage1_ckpt), "step": tr.state.step}))
    return {"checkpoint": str(tr.ckpt_path), "final": last, "wall_s": time.perf_counter() - t0}


def cli_train(args, resolve) -> dict:
    """``fardp train stage3 --from STAGE1_CKPT``: the config is the Stage 1 checkpoint's plus the overrides."""
    if not args.from_ckpt:
        raise FileNotFoundError("stage3 needs --from STAGE1_CKPT")
    tr = Stage3Trainer(resolve(args.from_ckpt), args.from_ckpt, args.data, args.out, show_progress=not args.quiet)
    return {"checkpoint": str(tr.ckpt_path), "final": tr.train()}
