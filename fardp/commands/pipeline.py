"""fardp pipeline: demos -> stage1 -> stage2 -> stage3 -> eval with resumable stages."""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from fardp.commands.tasks import add_task_argument, task_of
from fardp.policies.registry import DEFAULT_METHOD

HELP = "run demos -> stage1 -> stage2 -> stage3 -> eval for one task (finished stages are not redone)"
DESCRIPTION = """Run the whole FA-RDP pipeline on one simulated task.

  fardp pipeline --task dual_button_press --config cpu-small --out runs/button

With --demos, the demos stage takes an existing episode dataset instead of simulating one (an imported
LeRobot dataset, a real-robot recording); it is checked and copied into OUT/demos/:

  fardp import lerobot data/arm-lerobot --out data/arm.zarr
  fardp pipeline --task dual_button_press --demos data/arm.zarr --out runs/arm --stages demos,stage1,stage2,stage3

Each stage writes into OUT/<stage>/ and marks itself done (OUT/<stage>/DONE.json); rerunning the same
command skips finished stages and resumes an interrupted one from its last checkpoint."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    from fardp.pipeline import STAGE_ORDER

    add_task_argument(p)
    p.add_argument("--config", default="cpu-small", help="preset name or YAML path [cpu-small]")
    p.add_argument("--out", required=True, help="run folder")
    p.add_argument("--stages", default=",".join(STAGE_ORDER), help=f"comma-separated subset [{','.join(STAGE_ORDER)}]")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--method", default=DEFAULT_METHOD, help="registered method (fardp, dp, rdp, ...); training stages a "
                   "method does not have are skipped [fardp]")
    p.add_argument("--demos", default=None, metavar="DATASET",
                   help="episode dataset to train on instead of simulated demos (sets demos.dataset)")
    p.add_argument("overrides", nargs="*", metavar="key=value", help="config overrides")


def run(args) -> int:
    from tqdm.auto import tqdm

    from fardp.experiment import load_experiment, write_run_config
    from fardp.pipeline import STAGE_ORDER, JobSpec, StageHooks, run_stage

    task_of(args, "pipeline")
    stages = [s.strip() for s in args.stages.split(",") if s.strip()]
    unknown = [s for s in stages if s not in STAGE_ORDER]
    if unknown:
        raise SystemExit(f"fardp pipeline: unknown stage {unknown[0]!r} (stages: {', '.join(STAGE_ORDER)})")
    from fardp.policies.registry import method_names

    if args.method not in method_names():
        raise SystemExit(f"fardp pipeline: unknown method {args.method!r} (methods: {', '.join(method_names())})")
    if args.demos:
        # absolute, so that the spec stored in OUT/spec.json still names it from another directory
        args.overrides = list(args.overrides) + [f"demos.dataset={Path(args.demos).resolve()}"]
    from fardp.pipeline import unread_override

    if unread := unread_override(stages, args.overrides):
        raise SystemExit(f"fardp pipeline: {unread[1]}")
    cfg = load_experiment(args.config, args.overrides)  # resolved once, and validated before any work starts
    spec = JobSpec(task=args.task, method=args.method, preset=args.config, overrides=list(args.overrides),
                   stages=stages, seed=args.seed)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "spec.json").write_text(json.dumps(spec.__dict__, indent=1))
    write_run_config(cfg, out)  # OUT/config.yaml: what every stage of this command runs with
    results = {}
    with tqdm(total=len(stages) * 100, desc="pipeline", bar_format="{desc} |{bar}| {percentage:3.0f}% {postfix}") as bar:
        for i, stage in enumerate(stages):
            t0 = time.perf_counter()

            def progress(frac, msg, i=i):
                bar.n = int(100 * (i + min(max(frac, 0.0), 1.0)))
                bar.set_postfix_str(msg)
                bar.refresh()

            results[stage] = run_stage(stage, spec, out, StageHooks(on_progress=progress, on_log=lambda m: tqdm.write(m)),
                                       cfg)
            bar.n = 100 * (i + 1)
            bar.refresh()
            tqdm.write(f"{stage}: done in {time.perf_counter() - t0:.1f} s")
    print(json.dumps({k: {kk: vv for kk, vv in v.items() if kk != "final"} for k, v in results.items()}, default=str))
    return 0
