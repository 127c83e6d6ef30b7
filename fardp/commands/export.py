"""``fardp export lerobot``: write an episode dataset as a local LeRobot dataset."""
from __future__ import annotations

import argparse

HELP = "write an episode dataset (sim demos or robot recordings) as a local LeRobot dataset (format v3.0)"
DESCRIPTION = """Write a fardp episode dataset (from `fardp demos` or `fardp collect`) as a local LeRobot dataset
of format v3.0, for LeRobot's policies and dataset tools. Needs the [lerobot] extra (pyarrow, PyAV).

  fardp export lerobot --data data/button.zarr --out data/button-lerobot

One frame clock at 30 Hz (frame k at t0 + k/30 s). Wrench, TCP pose (observation.state) and TCP target
(action) are linearly interpolated onto it, which moves each 30 Hz sample only by its timing jitter.
Cameras (videos, AV1) and object poses (observation.lowdim) at 10 Hz are held: a frame shows the newest
sample at or before it, and each sample's own time is kept in the episode row, so that `fardp import
lerobot` gives them back at 10 Hz. Task, lane, success, seed and hidden parameters go into the episodes
table (meta/episodes). Writes local folders only; push to a hub with LeRobot's own tools if you want."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("format", choices=["lerobot"], help="the format to write (lerobot)")
    p.add_argument("--data", required=True, help="episode dataset to read (e.g. data/button.zarr)")
    p.add_argument("--out", required=True, help="new folder for the LeRobot dataset (must not exist or be empty)")
    p.add_argument("--robot-type", default=None, help="info.json robot_type [fardp_sim or fardp_real, from the dataset's source]")


def run(args) -> int:
    from fardp.data.lerobot import export_lerobot

    result = export_lerobot(args.data, args.out, robot_type=args.robot_type,
                            on_episode=_progress)
    print(f"wrote {result['episodes']} episodes ({result['frames']} frames at {result['fps']} Hz) as a LeRobot "
          f"{result['codebase_version']} dataset to {result['path']}")
    return 0


def _progress(i: int, n: int) -> None:
    import sys

    if sys.stdout.isatty():  # a count that overwrites itself; logs get only the summary line
        print(f"\repisode {i}/{n}", end="\n" if i == n else "", flush=True)
