"""``fardp demos``: collect scripted multimodal demonstrations in simulation."""
from __future__ import annotations

import argparse

from fardp.commands.tasks import add_task_argument, task_of

HELP = "collect scripted demonstrations of a sim task into an episode dataset (zarr)"
DESCRIPTION = """Run the scripted multimodal demonstrator on a simulated contact task and write the successful
episodes to an episode dataset (one zarr group per episode; wrench/TCP pose/targets at 30 Hz, cameras
and object poses at 10 Hz). Lanes are drawn uniformly at random per episode unless --lane is given.

example:
  fardp demos --task dual_button_press --episodes 60 --out data/button.zarr --workers 2
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_task_argument(p)
    p.add_argument("--episodes", type=int, default=60, help="number of successful episodes to write (default 60)")
    p.add_argument("--out", required=True, help="dataset directory to create or append to (e.g. data/button.zarr)")
    p.add_argument("--workers", type=int, default=2, help="simulation worker processes (default 2)")
    p.add_argument("--seed", type=int, default=0, help="base seed; episode i uses its own seed derived from it")
    p.add_argument("--lane", default=None, help="force one lane (right, middle_right, middle_left, left)")
    p.add_argument("--lanes-per-layout", type=int, default=1,
                   help="demos per layout, each through another lane (1-4; 4: the lane is random given the scene) [1]")
    p.add_argument("--preset", default=None, help="experiment preset or YAML whose 'sim' section to use")
    cams = p.add_mutually_exclusive_group()
    cams.add_argument("--cameras", dest="cameras", action="store_true", default=None, help="record wrist and third-view RGB")
    cams.add_argument("--no-cameras", dest="cameras", action="store_false", help="low-dim only (fast)")
    p.add_argument("--image-size", type=int, default=None, help="camera resolution in pixels (square)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args) -> int:
    from dataclasses import replace

    from fardp.sim.config import SimConfig
    from fardp.rigs.demos import collect_demos
    task_of(args, "demos")
    from fardp.records import LANES

    if args.lane is not None and args.lane not in LANES:
        raise SystemExit(f"fardp demos: error: unknown lane {args.lane!r}; lanes: {', '.join(LANES)}")
    from fardp.sim.config import check_lanes_per_layout

    try:
        check_lanes_per_layout(args.lanes_per_layout, args.lane)
    except ValueError as e:
        raise SystemExit(f"fardp demos: error: {e} (--lanes-per-layout, --lane)")
    if args.episodes < 1 or args.workers < 1:
        raise SystemExit("fardp demos: error: --episodes and --workers must be at least 1")
    sim = SimConfig()
    if args.preset:
        from fardp.experiment import load_experiment
        sim = load_experiment(args.preset).sim
    if args.cameras is not None:
        sim = replace(sim, cameras=args.cameras)
    if args.image_size is not None:
        sim = replace(sim, image_size=args.image_size)
    result = collect_demos(args.task, args.out, args.episodes, workers=args.workers, seed=args.seed, sim=sim,
                           lane=args.lane, progress=not args.no_progress, lanes_per_layout=args.lanes_per_layout)
    print(f"wrote {result['episodes']} episodes of {result['task']} to {result['path']} "
          f"({result['failed_attempts']} failed attempts, {result['wall_s']} s, {result['workers']} workers)")
    return 0 if result["episodes"] == args.episodes else 1
