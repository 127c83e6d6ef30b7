"""``fardp export lerobot``: write an episode dataset as a local LeRobot dataset; ``fardp export weights``: a
trained run as a weights-only policy folder."""
from __future__ import annotations

import argparse

HELP = ("write an episode dataset as a local LeRobot dataset (lerobot), or a trained run as a weights-only "
        "policy folder (weights)")
DESCRIPTION = """Write a fardp episode dataset (from `fardp demos` or `fardp collect`) as a local LeRobot dataset
of format v3.0, for LeRobot's policies and dataset tools. Needs the [lerobot] extra (pyarrow, PyAV).

  fardp export lerobot --data data/button.zarr --out data/button-lerobot

One frame clock at 30 Hz (frame k at t0 + k/30 s). Wrench, TCP pose (observation.state) and TCP target
(action) are linearly interpolated onto it, which moves each 30 Hz sample only by its timing jitter.
Cameras (videos, AV1) and object poses (observation.lowdim) at 10 Hz are held: a frame shows the newest
sample at or before it, and each sample's own time is kept in the episode row, so that `fardp import
lerobot` gives them back at 10 Hz. Task, lane, success, seed and hidden parameters go into the episodes
table (meta/episodes). Writes local folders only; push to a hub with LeRobot's own tools if you want.

  fardp export weights runs/switch --out benchmarks/checkpoints/dual_switch_toggle/fardp [--method fardp]

Writes the checkpoints the method's policy loads (FA-RDP: stages 1-3) as weights only: EMA parameters in
float16, resolved config, normaliser and model kwargs, no optimizer/scheduler/RNG state, plus manifest.json
(sha256 of each file, checked at load). `fardp eval --policy DIR` evaluates the folder (docs/benchmarks.md)."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("format", choices=["lerobot", "weights"], help="what to write: lerobot (a dataset) or weights "
                   "(a trained run's policy)")
    p.add_argument("run", nargs="?", default=None, help="weights: the trained run folder to export")
    p.add_argument("--data", default=None, help="lerobot: episode dataset to read (e.g. data/button.zarr)")
    p.add_argument("--out", required=True, help="new folder to write (must not exist or be empty)")
    p.add_argument("--method", default=None, help="weights: the run's registered method [from its checkpoints' "
                   "names: stage1/<method>.pt, else fardp]")
    p.add_argument("--eval-latency", default=None, help="weights: the latency model ('profile', 'measured' or "
                   "seconds) the folder's committed trials are charged under, written to its manifest; `fardp eval "
                   "--policy DIR` then defaults to it [not recorded: the run's eval.latency]")
    p.add_argument("--robot-type", default=None, help="info.json robot_type [fardp_sim or fardp_real, from the dataset's source]")


def run(args) -> int:
    if args.format == "weights":
        return _export_weights(args)
    if args.data is None or args.run is not None:
        raise SystemExit("fardp export lerobot: give the dataset as --data DATA (and no positional RUN)")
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


def _checked_latency(text):
    """--eval-latency as given (the manifest keeps what was written), after checking that it parses."""
    from fardp.eval.latency import parse_latency

    if text is None:
        return None
    try:
        parse_latency(text)
    except ValueError as e:
        raise SystemExit(f"fardp export weights: --eval-latency: {e}") from None
    return text


def _export_weights(args) -> int:
    from fardp.policies.weights_export import ExportError, export_weights

    if args.run is None or args.data is not None:
        raise SystemExit("fardp export weights: usage: fardp export weights RUN --out DIR [--method M]")
    try:
        m = export_weights(args.run, args.out, method=args.method,
                           eval_latency=_checked_latency(args.eval_latency))
    except (ExportError, KeyError) as e:
        raise SystemExit(f"fardp export weights: {e.args[0] if e.args else e}") from None
    print(f"wrote the {m['method']} policy of {args.run} ({', '.join(m['stages'])}; {m['dtype']}) to {args.out}: "
          f"{m['bytes'] / 1e6:.2f} MB in {len(m['files']) + 1} files")
    return 0
