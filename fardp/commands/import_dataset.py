"""``fardp import lerobot``: read a local LeRobot dataset into an episode dataset."""
from __future__ import annotations

import argparse

HELP = "read a local LeRobot dataset (format v3.0) into an episode dataset that fardp trains on"
DESCRIPTION = """Read a local LeRobot dataset of format v3.0 into a fardp episode dataset (zarr), which
`fardp train`, `fardp pipeline --demos` and the lab's jobs take as demos. Needs the [lerobot] extra.

  fardp import lerobot data/arm-lerobot --out data/arm.zarr \\
      --map observation.force=wrench --map observation.ee_pose=tcp_pose --map action.ee_pose=tcp_target

--map KEY=FIELD names which feature is which fardp stream: wrench (6: fx fy fz tx ty tz), tcp_pose and
tcp_target (7: x y z qw qx qy qz), lowdim (any vector), rgb_wrist and rgb_third (video or image features).
Without it, a dataset that fardp exported maps itself, and others use observation.state = tcp_pose,
observation.wrench = wrench, action = tcp_target, observation.images.wrist/third = cameras where present.
A dataset without a wrench is refused: FA-RDP needs one. Streams keep their own rates where the dataset
records them (a fardp export's 10 Hz cameras come back at their own times). In other datasets wrench, pose
and action come at the dataset's fps, and cameras and lowdim at fardp's 10 Hz observation rate.
Reads local folders only: download a hub dataset first with LeRobot's or the hub's own tools."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("format", choices=["lerobot"], help="the format to read (lerobot)")
    p.add_argument("src", metavar="DIR", help="local LeRobot dataset folder (holds meta/info.json)")
    p.add_argument("--out", required=True, help="episode dataset to create (e.g. data/arm.zarr; must not exist)")
    p.add_argument("--map", dest="mapping", action="extend", nargs="+", default=[], metavar="KEY=FIELD",
                   help="feature KEY is fardp stream FIELD (repeatable)")
    p.add_argument("--task", default=None, help="task name of the episode dataset [the dataset's own, else its first task]")
    p.add_argument("--max-frames", type=int, default=None, metavar="N",
                   help="refuse a dataset of more than N frames, counted from its parquet footers before any frame "
                        "is decoded [1,000,000]")
    p.add_argument("--max-data-mb", type=int, default=None, metavar="MB",
                   help="... or whose frame columns take more than MB uncompressed [1,024]")


def parse_mapping(items: list[str]) -> dict[str, str]:
    mapping = {}
    for item in items:
        key, sep, field = item.rpartition("=")
        if not sep or not key or not field:
            raise SystemExit(f"fardp import: error: --map {item!r} is not KEY=FIELD (e.g. observation.force=wrench)")
        mapping[key] = field
    return mapping


def run(args) -> int:
    from fardp.data.lerobot import import_lerobot

    from fardp.data.lerobot.guard import MAX_DATA_BYTES, MAX_FRAMES, ImportLimits

    limits = ImportLimits(max_frames=args.max_frames or MAX_FRAMES,
                          max_data_bytes=args.max_data_mb * 2**20 if args.max_data_mb else MAX_DATA_BYTES)
    result = import_lerobot(args.src, args.out, mapping=parse_mapping(args.mapping), task=args.task,
                            on_episode=_progress, limits=limits)
    for w in result["warnings"]:
        print(f"fardp import: warning: {w}")
    fields = ", ".join(f"{k} -> {f}" for k, f in result["fields"].items())
    print(f"wrote {result['episodes']} episodes of {result['task']} to {result['path']} ({fields})")
    return 0


def _progress(i: int, n: int) -> None:
    import sys

    if sys.stdout.isatty():  # a count that overwrites itself; logs get only the summary line
        print(f"\repisode {i}/{n}", end="\n" if i == n else "", flush=True)
