"""fardp eval: closed-loop trials of a trained policy in simulation."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from fardp.commands.tasks import add_task_argument, task_of
from fardp.policies.registry import DEFAULT_METHOD
from fardp.seeds import DEVELOPMENT, FINAL

HELP = "evaluate a trained run closed-loop in simulation (success, lanes, traces)"
DESCRIPTION = """Run closed-loop trials of a trained FA-RDP run through the latency-faithful harness.

  fardp eval --policy runs/button --task dual_button_press --trials 20

--policy is a run folder holding stage1/stage1.pt (and stage2/stage2.pt, stage3/stage3.pt when trained),
or, with --method NAME, a baseline's run folder (e.g. stage1/dp.pt): every method is evaluated by the
same harness, the same 100 Hz command layer and the same seeds. A weights folder written by `fardp export
weights` (benchmarks/checkpoints/<task>/<method>/) is evaluated the same way, its method read from its
manifest.json (whose sha256s are checked first). Without --latency such a folder is charged as its
committed cells were (its manifest's eval_latency: the latency profile for the re-test's cells), so

  fardp eval --policy benchmarks/checkpoints/dual_switch_toggle/fardp --task dual_switch_toggle --trials 20 --seed-start 30000

gives back the first 20 trials of that committed cell, field for field.
Each trial is written to --out as <name>.json + <name>.npz (outcome, failure category, pre-contact
lane, per-step traces of sigma, mode, wrench, TCP pose, commanded pose, contact, latency), the format
the lab service ingests. Seeds default to the development block 10000+ (fardp/seeds.py: calibration
20000+, final tables 30000-30099).

  fardp eval --policy runs/switch --task dual_switch_toggle --trials 100 --seed-start 30000 --latency profile"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--policy", "--run", dest="policy", required=True,
                   help="run folder with the stage checkpoints, or a weights folder (fardp export weights)")
    add_task_argument(p)
    p.add_argument("--trials", type=int, default=20, help="number of trials [20]")
    p.add_argument("--seeds", default=None, help="comma-separated seeds (overrides --trials/--seed-start)")
    p.add_argument("--seed-start", type=int, default=DEVELOPMENT.start,
                   help=f"first seed [{DEVELOPMENT.start}: the development block; final tables: {FINAL.start}]")
    p.add_argument("--latency", default=None,
                   help="what each policy call costs in sim time: 'measured' (wall clock), 'profile' (drawn per "
                        "call from the method's committed latency profile, seeded per trial: protocol v2), or "
                        "seconds [a committed weights folder's: the model its cells were charged under "
                        "(manifest eval_latency); else the run's eval.latency, else measured]")
    p.add_argument("--latency-profile", default=None, help="profile file [benchmarks/results/latency_profile.json]")
    p.add_argument("--mode", choices=["adaptive", "l", "h"], default=None,
                   help="adaptive (FA-RDP), l (low-frequency only), h (high-frequency only) "
                        "[the run's runtime.mode_policy, else eval.mode_policy: adaptive]")
    p.add_argument("--tau", type=float, default=None,
                   help="indicator threshold [the run's runtime.tau, else its calibration.json, else Stage 2's]")
    p.add_argument("--h-steps", type=int, default=None,
                   help="network calls per high-frequency control step, for the methods that take it (fardp, "
                        "hf_alone): 1 = one call at k = K, more = DDIM in mode h at every step [the run's]")
    p.add_argument("--method", default=None,
                   help="registered method of the run (fardp, dp, rdp, ...) [a weights folder's manifest, else fardp]")
    p.add_argument("--physics-shift", type=float, default=None, metavar="S",
                   help="draw every hidden parameter beyond its training range (lo, hi), uniformly in "
                        "[hi, hi + S * (hi - lo)], 0 <= S <= 1; recorded in each trial (docs/tasks.md) "
                        "[the run's eval.physics_shift: 0, the training range]")
    p.add_argument("--label", default=None, help="method name stored with the trials [METHOD, or fardp-<mode>]")
    p.add_argument("--out", default=None, help="folder for the trial records [POLICY/eval-TASK]")
    p.add_argument("--cell", default=None, metavar="FILE",
                   help="also write the trials as one committable cell (JSONL: a header with the config that ran, "
                        "the training seed, block, latency model, commit and the folder's manifest; one line per "
                        "trial), e.g. benchmarks/results/<campaign>/<task>/<row>/train_seed_<k>/<block>.jsonl, "
                        "which fardp-lab import-results reads")
    p.add_argument("--row", default=None, help="the table row the --cell names [the method]")
    p.add_argument("--quiet", action="store_true")


def parse_seeds(args) -> list[int]:
    if args.seeds:
        try:
            return [int(s) for s in args.seeds.split(",") if s.strip()]
        except ValueError as e:
            raise SystemExit(f"fardp eval: --seeds must be integers separated by commas ({e})")
    return [args.seed_start + i for i in range(args.trials)]


def committed_latency(manifest: dict | None):
    """The parsed latency model a weights folder's manifest records for its committed cells, or None."""
    from fardp.eval.latency import parse_latency
    from fardp.policies.weights_export import EVAL_LATENCY

    value = (manifest or {}).get(EVAL_LATENCY)
    return None if value is None else parse_latency(value)


def chosen_latency(args, manifest: dict | None):
    """The latency setting as given: --latency, else a committed weights folder's, the one its cells were charged
    under (manifest ``eval_latency``: the bare command reproduces them); None: the run's own ``eval.latency``."""
    from fardp.policies.weights_export import EVAL_LATENCY

    return args.latency if args.latency is not None else (manifest or {}).get(EVAL_LATENCY)


def ran_config(cfg, args, chosen):
    """The run's config with the evaluation that runs now: the latency model ``chosen`` (None: the run's own) and
    the seeds (--seed-start and --trials; a --seeds list leaves them), so that each trial's config says what it ran
    under."""
    from dataclasses import replace

    ev = cfg.eval
    if chosen is not None:
        try:
            chosen = float(chosen)  # seconds, as the config loader reads "eval.latency=0.01"
        except (TypeError, ValueError):
            pass
        ev = replace(ev, latency=chosen, latency_s=None)  # latency_s (older configs') would win over it
    if getattr(args, "latency_profile", None):
        ev = replace(ev, latency_profile=args.latency_profile)
    if not args.seeds:
        ev = replace(ev, seed_start=args.seed_start, trials=args.trials)
    return replace(cfg, eval=ev)


def run(args) -> int:
    from fardp.config import to_dict
    from fardp.eval.evaluate import evaluate, format_summary, sim_config_for, summarize
    from fardp.records import SUMMARY_FILE
    task_of(args, "eval")
    from fardp.policies.registry import build_policy, get_spec, method_names, runtime_options
    from fardp.policies.runtime_config import settle_runtime, with_runtime
    from fardp.vocabulary.runtime import tau_problem
    from fardp.experiment import load_run_config
    from fardp.rundir import ManifestError, RunDir

    try:
        manifest = RunDir(args.policy).manifest()
    except ValueError as e:
        raise SystemExit(f"fardp eval: {args.policy}: unreadable manifest.json ({e})") from None
    if args.method is None:
        args.method = manifest["method"] if manifest else DEFAULT_METHOD
    if args.method not in method_names():
        raise SystemExit(f"fardp eval: unknown method {args.method!r} (methods: {', '.join(method_names())})")
    # a method evaluated from another's run (hf_alone, hf_distilled: FA-RDP's) reads that method's folder too
    if manifest and manifest["method"] not in (args.method, get_spec(args.method).evaluates_run_of):
        raise SystemExit(f"fardp eval: {args.policy} holds a {manifest['method']!r} policy, not {args.method!r}")
    run_dir = Path(args.policy)
    try:
        cfg = load_run_config(run_dir)
    except ManifestError as e:  # a weights folder whose files changed since export: evaluate nothing
        raise SystemExit(f"fardp eval: {e}") from None
    if args.physics_shift is not None:  # recorded in the trials' config, as it ran
        from dataclasses import replace

        try:
            cfg = replace(cfg, eval=replace(cfg.eval, physics_shift=args.physics_shift))
        except ValueError as e:
            raise SystemExit(f"fardp eval: --physics-shift: {e}") from None
    # the run-time switches (--mode, --tau) go to the methods that declare them in the registry; each option is
    # settled once, flag > the run's runtime config > its calibration > Stage 2, and the trials record what ran
    options = runtime_options(args.method)
    if args.tau is not None and (why := tau_problem(args.tau)):
        raise SystemExit(f"fardp eval: --tau {why}")
    if args.h_steps is not None and args.h_steps < 1:
        raise SystemExit(f"fardp eval: --h-steps must be at least 1, got {args.h_steps}")
    flags = {"tau": args.tau, "mode_policy": args.mode, "h_steps": args.h_steps,
             # the command has run FA-RDP's policy on one intra-op thread; it keeps doing so (measured latency)
             "threads": 1 if "threads" in options else None}
    try:
        settled = settle_runtime(args.method, run_dir, cfg, flags)
    except ValueError as e:
        raise SystemExit(f"fardp eval: {e}") from None
    runtime = settled.options()
    make_policy = lambda: build_policy(args.method, run_dir, cfg, **runtime)  # noqa: E731
    mode = settled.mode_policy or "adaptive"
    default_label = args.method if "mode_policy" not in options or mode == "adaptive" else f"{args.method}-{mode}"
    if settled.h_steps is not None:  # a variant of the method: named so
        default_label += f"-h{settled.h_steps}"
    method = args.label or default_label
    out = Path(args.out) if args.out else run_dir / f"eval-{args.task}"
    from fardp.eval.latency import check_profile_fits, describe, parse_latency

    chosen = chosen_latency(args, manifest)
    try:
        latency = parse_latency(chosen) if chosen is not None else cfg.eval.latency_spec()
    except ValueError as e:
        raise SystemExit(f"fardp eval: --latency: {e}") from None
    cfg = ran_config(cfg, args, chosen)
    try:
        check_profile_fits(latency, runtime)
    except ValueError as e:
        raise SystemExit(f"fardp eval: --h-steps: {e}") from None
    try:
        records = evaluate(make_policy, args.task, parse_seeds(args),
                           sim_config_for(cfg.sim, cfg.model.obs), latency, method=method,
                           config=to_dict(with_runtime(cfg, settled)),
                           out_dir=out, progress=not args.quiet, profile_method=args.method,
                           latency_profile=args.latency_profile or cfg.eval.latency_profile or None,
                           physics_shift=cfg.eval.physics_shift)
    except (FileNotFoundError, KeyError) as e:  # no profile, or none for this method: say so, run nothing
        raise SystemExit(f"fardp eval: {e.args[0] if e.args else e}") from None
    print(f"latency model: {describe(latency)}" + (f"; physics shift {cfg.eval.physics_shift:g} (hidden parameters "
          "beyond their training range)" if cfg.eval.physics_shift else ""))
    s = summarize(records)
    print(format_summary(s, f"{method} on {args.task}: "))
    (out / SUMMARY_FILE).write_text(json.dumps(s, indent=1))
    if args.cell:
        path = write_trials_cell(Path(args.cell), records, args, manifest, cfg)
        print(f"cell: {path}")
    return 0


def write_trials_cell(path: Path, records, args, manifest: dict | None, cfg) -> Path:
    """The trials as one committed cell (``fardp.eval.trial_rows.records_cell``): what a campaign's export writes
    for a cell its lab ran, here for one this command ran."""
    from fardp.config import to_dict
    from fardp.eval.trial_rows import records_cell, write_cell
    from fardp.provenance import code_commit

    header, lines = records_cell(records, args.task, args.row or args.method, args.method, cfg.stage1.optim.seed,
                                 config=to_dict(cfg), commit=code_commit(), policy=str(args.policy),
                                 weights_commit=(manifest or {}).get("commit"),
                                 weights=(manifest or {}).get("files"), command="fardp eval " + " ".join(_argv_of(args)))
    return write_cell(path, header, lines)


def _argv_of(args) -> list[str]:
    """The options that chose what ran, as a command line (for the cell's header)."""
    out = ["--policy", str(args.policy), "--task", args.task]
    for flag, value in (("--method", args.method), ("--seeds", args.seeds), ("--latency", args.latency),
                        ("--mode", args.mode), ("--tau", args.tau), ("--h-steps", args.h_steps),
                        ("--physics-shift", args.physics_shift)):
        if value is not None:
            out += [flag, str(value)]
    if not args.seeds:
        out += ["--seed-start", str(args.seed_start), "--trials", str(args.trials)]
    return out
