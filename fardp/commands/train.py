"""fardp train STAGE: run one training stage from the command line."""
from __future__ import annotations

import argparse
import importlib
import json
import sys
from pathlib import Path

HELP = "train a stage: stage1 (joint multi-frequency diffusion), stage2 (indicator), stage3 (MCD)"
DESCRIPTION = """Train one FA-RDP stage.

  fardp train stage1 --config configs/cpu-small.yaml --data demos.zarr --out runs/button [key=value ...]
  fardp train stage2 --from runs/button/stage1.pt --data demos.zarr --out runs/button [key=value ...]
  fardp train stage3 --from runs/button/stage1.pt --data demos.zarr --out runs/button [key=value ...]

Overrides are dotted config keys, e.g. stage1.steps=2000 model.d_model=64. A run resumes from the
checkpoint in --out if one exists (same optimizer, EMA and RNG state)."""

STAGE_MODULES = {"stage1": "fardp.training.stage1", "stage2": "fardp.training.stage2", "stage3": "fardp.training.stage3"}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("stage", choices=sorted(STAGE_MODULES), help="which stage to train")
    p.add_argument("--config", default="cpu-small", help="preset name (tiny, cpu-small, paper) or YAML path [cpu-small]")
    p.add_argument("--data", required=True, help="episode dataset (zarr) written by `fardp demos` or a robot recorder")
    p.add_argument("--out", required=True, help="output folder for the checkpoint")
    p.add_argument("--from", dest="from_ckpt", default=None, help="stage 1 checkpoint (stage2/stage3)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("overrides", nargs="*", metavar="key=value", help="config overrides")


def run(args) -> int:
    mod = importlib.import_module(STAGE_MODULES[args.stage])
    result = mod.cli_train(args)
    print(json.dumps(result, default=str))
    return 0
