"""The one network trainer: any registered method's network with the shared loop (AdamW, EMA, atomic
checkpoints, exact resume). FA-RDP's Stage 1 (:class:`fardp.training.stage1.Stage1Trainer`) is this trainer on
FA-RDP's network.

Every network is built by ``ModelClass.build(cfg, lowdim_dim, n_cameras, teacher)`` (the registry's model) and
trained through its ``compute_loss(batch, generator) -> (loss, info)`` on the same windows.
A network that distils a teacher (Consistency Policy) gets the Stage 1 FA-RDP model as ``teacher``, the
teacher's normaliser, and may expose ``update_target()``, called after every optimiser step.

Checkpoints: ``<out>/<method>.pt`` with the resolved experiment config, the network's build arguments,
the normaliser and the loop state (EMA weights are what inference loads).
"""
from __future__ import annotations

import time
from pathlib import Path

import torch

from fardp.config import to_dict
from fardp.data.episodes import EpisodeDataset
from fardp.data.windows import Normalizer, build_windows, to_torch
from fardp import rundir
from fardp.policies.registry import network_class
from fardp.policies.weights import load_network
from fardp.rundir import method_checkpoint_name as checkpoint_name
from fardp.training.config import OptimConfig
from fardp.training.loop import LoopState, make_state, run_loop


class NetworkTrainer:
    """Owns the data, the network and the loop state of one run of a method's network; ``train()`` runs or
    resumes it. ``ckpt_name``: the checkpoint's file in ``out_dir`` [``<method>.pt``]."""

    def __init__(self, cfg, method: str, data_path: str | Path, out_dir: str | Path, optim: OptimConfig | None = None,
                 teacher_ckpt: str | Path | None = None, stage: str = "stage1", show_progress: bool = True,
                 ckpt_name: str | None = None):
        self.cfg, self.method, self.stage = cfg, method, stage
        self.optim = optim or cfg.stage1.optim
        self.data_path, self.out_dir, self.show_progress = Path(data_path), Path(out_dir), show_progress
        self.windows = build_windows(cfg, self.data_path, "train")
        teacher = None
        self.teacher_ckpt = Path(teacher_ckpt) if teacher_ckpt else None
        if self.teacher_ckpt is not None:  # a distilled baseline inherits the teacher's normalisation
            teacher, self.normalizer, _, _ = load_network(self.teacher_ckpt)
        else:
            self.normalizer = self.windows.fit_normalizer()
        lowdim = self.windows.arrays["lowdim"].shape[-1] if "lowdim" in self.windows.arrays else 0
        self.model_kwargs = {"lowdim_dim": lowdim, "n_cameras": len(cfg.data.cameras)}
        torch.manual_seed(self.optim.seed)  # the initial weights depend on the seed alone
        model_cls = network_class(method)
        self.model = model_cls.build(cfg, teacher=teacher, **self.model_kwargs)
        self.state: LoopState = make_state(self.model, self.optim)
        self.ckpt_path = self.out_dir / (ckpt_name or checkpoint_name(method))
        if self.ckpt_path.exists():  # resume: same optimizer, EMA, schedule and RNG state
            ck = rundir.load(self.ckpt_path)
            self.state.load_state_dict(ck["state"])
            self.normalizer = Normalizer.from_state_dict(ck["normalizer"])

    def loss(self, state: LoopState):
        if state.step > 0 and hasattr(self.model, "update_target"):
            self.model.update_target()  # a consistency target follows theta after every optimiser step
        batch = self.windows.training_batch(state.np_rng, self.optim.batch_size, self.normalizer)
        batch = to_torch(batch, self.optim.device)
        return self.model.compute_loss(batch, generator=state.torch_gen)

    def save(self, state: LoopState) -> Path:
        parent = {"parent": str(self.teacher_ckpt), "parent_sha256": rundir.sha256(self.teacher_ckpt)} \
            if self.teacher_ckpt else {"parent": None}
        return rundir.save_atomic({
            "stage": self.stage, "method": self.method, "config": to_dict(self.cfg), "state": state.state_dict(),
            "model_kwargs": self.model_kwargs, "normalizer": self.normalizer.state_dict(),
            "task": EpisodeDataset(self.data_path).task, "episodes": list(self.windows.episodes),
            "data_path": str(self.data_path), **parent,
        }, self.ckpt_path)

    def train(self, on_metrics=lambda m: None, check_cancel=lambda: None, on_checkpoint=lambda p: None,
              stop_at: int | None = None) -> dict:
        return run_loop(self.state, self.optim, self.loss, lambda st: on_checkpoint(self.save(st)), on_metrics,
                        check_cancel, desc=f"{self.method} {self.stage}", show_progress=self.show_progress,
                        stop_at=stop_at)


# ----- pipeline and CLI entry points ---------------------------------------------------------------------
def _train_stage(spec, workdir: Path, hooks, cfg, stage: str, optim_of, teacher: Path | None) -> dict:
    t0 = time.perf_counter()
    tr = NetworkTrainer(cfg, spec.method, Path(workdir) / "demos" / "demos.zarr", Path(workdir) / stage,
                         optim=optim_of(cfg), teacher_ckpt=teacher, stage=stage, show_progress=False)
    total = tr.optim.steps

    def metrics(m):
        hooks.on_metrics({"stage": stage, "method": spec.method, **m})
        hooks.on_progress(m["step"] / total, f"{spec.method} {stage} step {m['step']}/{total} loss {m['loss']:.4f}")

    last = tr.train(metrics, hooks.check_cancel, lambda p: hooks.on_checkpoint(
        p, {"stage": stage, "method": spec.method, "parent": str(teacher) if teacher else None, "step": tr.state.step}))
    return {"checkpoint": str(tr.ckpt_path), "method": spec.method, "final": last, "wall_s": time.perf_counter() - t0}


def run_stage(spec, workdir: Path, hooks, cfg) -> dict:
    """Pipeline entry (stage1 of a baseline): train on ``workdir/demos/demos.zarr`` into ``workdir/stage1/``."""
    return _train_stage(spec, workdir, hooks, cfg, "stage1", lambda cfg: cfg.stage1.optim, None)


def cli_train(args, resolve) -> dict:
    """``fardp train <stage> --method M``: the config is the command's preset plus overrides (``resolve()``)."""
    cfg = resolve()
    t0 = time.perf_counter()
    teacher = getattr(args, "from_ckpt", None)
    optim = cfg.stage3.optim if args.stage == "stage3" else cfg.stage1.optim
    tr = NetworkTrainer(cfg, args.method, args.data, args.out, optim=optim, teacher_ckpt=teacher, stage=args.stage,
                         show_progress=not args.quiet)
    last = tr.train()
    return {"checkpoint": str(tr.ckpt_path), "method": args.method, "final": last,
            "wall_s": round(time.perf_counter() - t0, 1)}
