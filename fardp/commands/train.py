"""fardp train STAGE: run one training stage from the command line."""
from __future__ import annotations

import argparse
import importlib
import json
import sys
from pathlib import Path

from fardp.policies.registry import DEFAULT_METHOD

HELP = "train a stage of FA-RDP (stage1 diffusion, stage2 indicator, stage3 MCD) or of a baseline (--method)"
DESCRIPTION = """Train one FA-RDP stage.

  fardp train stage1 --config configs/cpu-small.yaml --data demos.zarr --out runs/button [key=value ...]
  fardp train stage2 --from runs/button --data demos.zarr --out runs/button [key=value ...]
  fardp train stage3 --from runs/button --data demos.zarr --out runs/button [key=value ...]

OUT is a run folder, laid out as the pipeline's: OUT/config.yaml (this command's resolved config) and
OUT/<stage>/<checkpoint> (OUT/stage1/stage1.pt, ...). --from takes a run folder (its Stage 1 checkpoint) or a
checkpoint file (also one of an older, flat run: runs/old/stage1.pt).

Baselines (paper §V-B) train with --method NAME through the same loop on the same data; `fardp train
stage1 --method dp ...` writes OUT/stage1/dp.pt. What each stage means depends on the method: hf_alone is
FA-RDP's stage1, hf_distilled its stage1 + stage3, consistency distils a stage-1 teacher in stage3
(--from STAGE1_CKPT); dp, rdp, implicit_rdp, regression and meanflow have a stage1 only.

Overrides are dotted config keys, e.g. stage1.optim.steps=2000 model.d_model=64 baselines.dp.ddim_steps=16;
threads=1 sets every stage's optim.threads (older keys such as stage1.steps still work).
A run resumes from the checkpoint in --out if one exists (same optimizer, EMA and RNG state)."""

from fardp.vocabulary.stages import TRAINING_STAGES as STAGES  # noqa: E402  (the stages `fardp train` runs)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("stage", choices=STAGES, help="which stage to train")
    p.add_argument("--method", default=DEFAULT_METHOD, help=f"registered method (fardp, dp, rdp, ...) [{DEFAULT_METHOD}]")
    p.add_argument("--config", default="cpu-small", help="preset name (tiny, cpu-small, paper) or YAML path [cpu-small]")
    p.add_argument("--data", required=True, help="episode dataset (zarr) written by `fardp demos` or a robot recorder")
    p.add_argument("--out", required=True, help="run folder (the checkpoint goes to OUT/STAGE/)")
    p.add_argument("--from", dest="from_ckpt", default=None,
                   help="stage 1 run folder or checkpoint (stage2/stage3, consistency)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("overrides", nargs="*", metavar="key=value", help="config overrides")


def run(args) -> int:
    from fardp.policies.registry import get_spec, method_names, stage_module

    if args.method not in method_names():
        raise SystemExit(f"fardp train: unknown method {args.method!r} (methods: {', '.join(method_names())})")
    module = stage_module(args.method, args.stage)
    if module is None:
        have = ", ".join(get_spec(args.method).stages) or "none"
        raise SystemExit(f"fardp train: method {args.method!r} has no {args.stage} (its stages: {have})")
    from fardp.experiment import checkpoint_config, load_experiment, write_run_config
    from fardp.rundir import RunDir

    run = RunDir(args.out)
    if args.from_ckpt and Path(args.from_ckpt).is_dir():  # a run folder: its Stage 1 checkpoint (either layout)
        args.from_ckpt = str(RunDir(args.from_ckpt).find("stage1"))
    args.out = str(run.stage_dir(args.stage))  # the one layout: RUN/<stage>/<checkpoint>

    def resolve(checkpoint=None):
        """The command's config, resolved once and written to RUN/config.yaml: a Stage 1 checkpoint's plus the
        overrides (Stages 2 and 3 of FA-RDP continue it), else the preset plus the overrides."""
        cfg = checkpoint_config(checkpoint, args.overrides) if checkpoint else load_experiment(args.config, args.overrides)
        write_run_config(cfg, run.root)
        return cfg

    mod = importlib.import_module(module)
    result = mod.cli_train(args, resolve)
    print(json.dumps(result, default=str))
    return 0
