"""``fardp`` command line. Each subcommand lives in ``fardp/commands/<name>.py`` exposing
``HELP`` (one line), ``add_arguments(parser)`` and ``run(args) -> int``; modules are imported
only for the command that runs, so ``fardp --help`` stays fast."""
from __future__ import annotations

import argparse
import importlib
import sys

from fardp import threads

COMMANDS = {
    "train": "fardp.commands.train",
    "demos": "fardp.commands.demos",
    "render": "fardp.commands.render",
    "eval": "fardp.commands.eval",
    "calibrate": "fardp.commands.calibrate",
    "pipeline": "fardp.commands.pipeline",
    "collect": "fardp.commands.collect",
    "deploy": "fardp.commands.deploy",
    "export": "fardp.commands.export",
    "import": "fardp.commands.import_dataset",
}


def _available():
    for name, mod in COMMANDS.items():
        try:
            spec = importlib.util.find_spec(mod)
        except ModuleNotFoundError:
            spec = None
        if spec is not None:
            yield name, mod


def build_parser() -> argparse.ArgumentParser:
    # --threads is read by main() before anything imports torch (_early_threads); argparse only checks and documents it
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--threads", type=int, default=argparse.SUPPRESS, metavar="N",
                        help="torch intra-op threads for every stage of this command (default: each config's "
                             "threads; at most the usable cores either way, see fardp.threads)")
    parser = argparse.ArgumentParser(
        prog="fardp", parents=[common],
        description="FA-RDP: train, evaluate and inspect frequency-adaptive reactive diffusion policies.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, mod in _available():
        m = importlib.import_module(mod)
        p = sub.add_parser(name, help=m.HELP, description=getattr(m, "DESCRIPTION", m.HELP),
                           formatter_class=argparse.RawDescriptionHelpFormatter, parents=[common])
        m.add_arguments(p)
        p.set_defaults(_run=m.run)
    return parser


def _early_threads(argv: list[str]) -> int | None:
    """The command's ``--threads N``, read before any command module (and so torch) is imported."""
    for i, a in enumerate(argv):
        value = argv[i + 1] if a == "--threads" and i + 1 < len(argv) else a[len("--threads="):] \
            if a.startswith("--threads=") else None
        if value is not None:
            return int(value) if value.isdigit() else None  # argparse reports a bad value
    return None


def main(argv: list[str] | None = None) -> int:
    # the wait policy reaches libgomp only if set before torch loads, so this comes before the commands import
    threads.configure_process(_early_threads(sys.argv[1:] if argv is None else argv))
    parser = build_parser()
    # key=value overrides may come anywhere after the command (argparse would stop at the first option).
    args, extra = parser.parse_known_args(argv)
    bad = [x for x in extra if x.startswith("-") or "=" not in x]
    if bad or (extra and not hasattr(args, "overrides")):
        parser.error(f"unrecognized arguments: {' '.join(bad or extra)}")
    if extra:
        args.overrides = list(args.overrides or []) + extra
    if not getattr(args, "_run", None):
        parser.print_help()
        return 1
    from fardp.config import ConfigError
    from fardp.data.episodes import EpisodeError

    try:
        return int(args._run(args) or 0)
    except (ConfigError, EpisodeError, FileNotFoundError) as e:
        print(f"fardp {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"fardp {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
