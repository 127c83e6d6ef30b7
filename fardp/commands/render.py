"""``fardp render``: a contact sheet of one scripted episode from both cameras."""
from __future__ import annotations

import argparse

from fardp.commands.tasks import add_task_argument, task_of

HELP = "write a PNG contact sheet of a scripted sim episode (wrist camera row, third-view row)"
DESCRIPTION = """Run the scripted demonstrator on one seed of a sim task with both cameras on and write a grid
of frames, evenly spaced over the episode: the wrist camera on the top row, the third view below.

example:
  fardp render --task dual_box_flip --seed 0 --out docs/img/dual_box_flip.png
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_task_argument(p)
    p.add_argument("--seed", type=int, default=0, help="episode seed (layout, hidden parameters, lane)")
    p.add_argument("--out", required=True, help="PNG file to write")
    p.add_argument("--frames", type=int, default=8, help="columns: instants of the episode (default 8)")
    p.add_argument("--size", type=int, default=160, help="tile size in pixels (default 160)")
    p.add_argument("--lane", default=None, help="force a lane (right, middle_right, middle_left, left)")


def run(args) -> int:
    from fardp.sim.render import render_episode
    task_of(args, "render")
    from fardp.records import LANES

    if args.lane is not None and args.lane not in LANES:
        raise SystemExit(f"fardp render: error: unknown lane {args.lane!r}; lanes: {', '.join(LANES)}")
    r = render_episode(args.task, args.seed, args.out, frames=args.frames, size=args.size, lane=args.lane)
    print(f"wrote {r['path']}: {r['task']} seed {r['seed']}, lane {r['lane']}, {r['outcome']}, frames at {r['times']} s")
    return 0
