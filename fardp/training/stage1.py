"""Stage 1: joint multi-frequency diffusion training of the shared backbone (paper Eq. 4)."""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import torch

from fardp.config import to_dict
from fardp.data.episodes import EpisodeDataset
from fardp.data.windows import Normalizer, WindowDataset
from fardp.data.windows import build_windows, to_torch  # noqa: F401  (moved to fardp.data.windows; old imports)
from fardp.policies.fardp.model import FARDPModel
from fardp.policies.weights import load_fardp_network
from fardp.training import checkpoint
from fardp.training.loop import LoopState, make_state, run_loop

CKPT_NAME = "stage1.pt"


def build_model(cfg, windows: WindowDataset) -> FARDPModel:
    lowdim_dim = windows.arrays["lowdim"].shape[-1] if "lowdim" in windows.arrays else 0
    return FARDPModel.build(cfg, lowdim_dim=lowdim_dim, n_cameras=len(cfg.data.cameras))


@dataclass
class Stage1Trainer:
    """Owns the data, the model and the loop state of a Stage 1 run; ``train()`` runs or resumes it."""

    cfg: object  # ExperimentConfig
    data_path: Path
    out_dir: Path
    show_progress: bool = True

    def __post_init__(self):
        self.out_dir = Path(self.out_dir)
        self.windows = build_windows(self.cfg, self.data_path, "train")
        self.normalizer = self.windows.fit_normalizer()
        torch.manual_seed(self.cfg.stage1.optim.seed)  # the initial weights depend on the seed alone
        self.model = build_model(self.cfg, self.windows)
        self.state: LoopState = make_state(self.model, self.cfg.stage1.optim)
        self.ckpt_path = self.out_dir / CKPT_NAME
        if self.ckpt_path.exists():  # resume: same optimizer, EMA, schedule and RNG state
            ck = checkpoint.load(self.ckpt_path)
            self.state.load_state_dict(ck["state"])
            self.normalizer = Normalizer.from_state_dict(ck["normalizer"])

    def loss(self, state: LoopState):
        batch = self.windows.training_batch(state.np_rng, self.cfg.stage1.optim.batch_size, self.normalizer)
        batch = to_torch(batch, self.cfg.stage1.optim.device)
        return self.model.compute_loss(batch, generator=state.torch_gen)

    def save(self, state: LoopState) -> Path:
        return checkpoint.save_atomic({
            "stage": "stage1", "method": FARDPModel.METHOD, "config": to_dict(self.cfg), "state": state.state_dict(),
            "model_kwargs": {"lowdim_dim": self.model.lowdim_dim, "n_cameras": self.model.n_cameras},
            "normalizer": self.normalizer.state_dict(), "task": self.windows_task(),
            "episodes": list(self.windows.episodes), "data_path": str(self.data_path),
        }, self.ckpt_path)

    def windows_task(self) -> str:
        return EpisodeDataset(self.data_path).task

    def train(self, on_metrics=lambda m: None, check_cancel=lambda: None, on_checkpoint=lambda p: None,
              stop_at: int | None = None) -> dict:
        def save(state):
            on_checkpoint(self.save(state))

        return run_loop(self.state, self.cfg.stage1.optim, self.loss, save, on_metrics, check_cancel,
                        desc="stage1", show_progress=self.show_progress, stop_at=stop_at)


def load_frozen_stage1(path: str | Path):
    """(frozen Stage 1 model, normaliser): where Stages 2 and 3 start."""
    model, normalizer, _, _ = load_fardp_network(path)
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
