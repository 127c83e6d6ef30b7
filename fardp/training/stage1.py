"""Stage 1: joint multi-frequency diffusion training of the shared backbone (paper Eq. 4)."""
from __future__ import annotations

import time
from pathlib import Path

from fardp.data.windows import WindowDataset
from fardp.policies.fardp.model import FARDPModel
from fardp.policies.weights import load_network
from fardp.training.baseline import NetworkTrainer

CKPT_NAME = "stage1.pt"


def build_model(cfg, windows: WindowDataset) -> FARDPModel:
    lowdim_dim = windows.arrays["lowdim"].shape[-1] if "lowdim" in windows.arrays else 0
    return FARDPModel.build(cfg, lowdim_dim=lowdim_dim, n_cameras=len(cfg.data.cameras))


class Stage1Trainer(NetworkTrainer):
    """FA-RDP's Stage 1 (joint multi-frequency diffusion, paper Eq. 4): the one network trainer on FA-RDP's
    network with Stage 1's optimiser, saving ``stage1.pt`` (the file every FA-RDP-network method's run reads)."""

    def __init__(self, cfg, data_path: str | Path, out_dir: str | Path, show_progress: bool = True):
        super().__init__(cfg, FARDPModel.METHOD, data_path, out_dir, optim=cfg.stage1.optim, stage="stage1",
                         show_progress=show_progress, ckpt_name=CKPT_NAME)


def load_frozen_stage1(path: str | Path):
    """(frozen Stage 1 model, normaliser): where Stages 2 and 3 start."""
    model, normalizer, _, _ = load_network(path)
    model.requires_grad_(False)
    return model, normalizer


def run_stage(spec, workdir: Path, hooks, cfg) -> dict:
    """Pipeline entry: train on ``workdir/demos/demos.zarr`` into ``workdir/stage1/``. ``cfg``: the run's config."""
    t0 = time.perf_counter()
    trainer = Stage1Trainer(cfg, Path(workdir) / "demos" / "demos.zarr", Path(workdir) / "stage1", show_progress=False)
    total = cfg.stage1.optim.steps

    def metrics(m):
        hooks.on_metrics({"stage": "stage1", **m})
        hooks.on_progress(m["step"] / total, f"stage1 step {m['step']}/{total} loss {m['loss']:.4f}")

    last = trainer.train(metrics, hooks.check_cancel,
                         lambda p: hooks.on_checkpoint(p, {"stage": "stage1", "parent": None, "step": trainer.state.step}))
    return {"checkpoint": str(trainer.ckpt_path), "final": last, "wall_s": time.perf_counter() - t0}


def cli_train(args, resolve) -> dict:
    """``fardp train stage1``; ``resolve(checkpoint=None)`` is the command's config (preset + overrides)."""
    cfg = resolve()
    t0 = time.perf_counter()
    trainer = Stage1Trainer(cfg, Path(args.data), Path(args.out), show_progress=not args.quiet)
    last = trainer.train()
    return {"checkpoint": str(trainer.ckpt_path), "final": last, "wall_s": round(time.perf_counter() - t0, 1)}
