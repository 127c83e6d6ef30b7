"""Train and evaluate FA-RDP and every baseline in sim, and print the paper's Tables I-III (k/n per task with
Wilson 95% intervals, average success) plus each method's median control-step latency.

    python benchmarks/paper_tables.py --preset tiny --trials 2 --tasks dual_button_press      # minutes
    python benchmarks/paper_tables.py --preset cpu-small --trials 20                          # hours, 2 cores

Per task: scripted demos (``--demos`` episodes, default the preset's), then one FA-RDP run (stage1-3; hf_alone
and hf_distilled are evaluated from its checkpoints, consistency distils its Stage 1), and one run per other
baseline, all through ``fardp.pipeline`` with the same preset, data and seeds. Every trial goes through
``fardp.eval.evaluate`` (latency-faithful, shared 100 Hz command layer). Runs resume: finished stages are not
redone, so an interrupted benchmark continues where it stopped. Results: OUT/results.json, or ``--results FILE``.

The results file is merged, not overwritten: a row (method, task) already in it is not trained or evaluated
again (``--redo`` forces it), and every finished row is written at once. A full cpu-small run is about a day
on 2 cores, so it can be spread over several machines or sessions that share one results file, e.g. the one
kept in the repository:

    python benchmarks/paper_tables.py --tasks dual_button_press --methods regression \
        --results benchmarks/results/paper_tables_cpu-small.json

Protocol v2 (docs/protocol.md), the protocol of every table that is compared: ``--protocol v2`` charges each
call from the committed latency profile (``eval.latency=profile``), takes its seeds from the final block
30000-30099 (and refuses any other), records the demos' hash and refuses rows trained on other demos, and writes
one JSONL per cell (one line per trial) beside the results file, under ``<results stem>/<task>/<row>.jsonl``.

    python benchmarks/paper_tables.py --protocol v2 --trials 100 --tasks dual_switch_toggle \
        --methods fardp implicit_rdp --results benchmarks/results/protocol_v2_switch.json
    python benchmarks/paper_tables.py --results benchmarks/results/protocol_v2_switch.json --print-only --verdicts

A data setting that belongs to one task (``data.end_at_retract`` for the box) is a task override: every row of
that task trains under it, the results file records it per task and refuses rows made under another list.

    python benchmarks/paper_tables.py --protocol v2 ... --task-override dual_box_flip data.end_at_retract=true -- ...

A row already measured under exactly this file's protocol, in another results file, can be carried over instead of
being made again (``--adopt-from OTHER.json``): it is taken only if its stored config, demos, seeds, latency
profile and trial count are this file's, and any difference is named.
"""
from __future__ import annotations

import argparse
import fcntl
import json
import os
import shutil
import sys
import time
from pathlib import Path


REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from fardp.seeds import BLOCKS, FINAL  # noqa: E402
from fardp.vocabulary.config_keys import SPEED_ONLY_KEYS, matches  # noqa: E402
from fardp.vocabulary.stages import TRAINING_STAGES  # noqa: E402
from fardp.vocabulary.tasks import TASK_NAMES  # noqa: E402

# the tables' rows, variants and labels are the project's one vocabulary (fardp.eval.tables)
from fardp.eval.tables import LABELS, TABLES, TASK_COLUMNS, VARIANTS, all_rows, base_method  # noqa: E402,F401
TRAIN_STAGES = list(TRAINING_STAGES)


def log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)


def link(src: Path, dst: Path) -> None:
    if not dst.exists():
        dst.parent.mkdir(parents=True, exist_ok=True)
        dst.symlink_to(src.resolve(), target_is_directory=src.is_dir())


def shared_run(method: str) -> str | None:
    """The method whose run folder a method is evaluated from (the registry's ``evaluates_run_of``: hf_*)."""
    from fardp.policies.registry import METHODS

    return METHODS[method].evaluates_run_of if method in METHODS else None


def stage1_of(method: str) -> str | None:
    """The method whose Stage 1 network a method's own run starts from (the registry's ``stage1_of``:
    Consistency distils FA-RDP's): its run links that run's Stage 1 instead of training one."""
    from fardp.policies.registry import METHODS

    return METHODS[method].stage1_of if method in METHODS else None


def base_runs(rows) -> list[str]:
    """The methods other rows build on (evaluated from their run, or starting from their Stage 1)."""
    return sorted({b for m in rows for b in (shared_run(base_method(m)), stage1_of(base_method(m))) if b})


def stages_needed(base: str, todo: list[str]) -> list[str]:
    """The stages of a base method's run that a task's wanted rows need: all three for the method itself and the
    rows evaluated from its run, only Stage 1 when the rows left merely start from that network, else none."""
    if any(m == base or shared_run(m) == base for m in todo):
        return TRAIN_STAGES
    return ["stage1"] if any(stage1_of(m) == base for m in todo) else []


def train_method(method: str, task: str, root: Path, demos: Path, preset: str, overrides: list[str],
                 stages: list[str] = TRAIN_STAGES) -> Path:
    """The run folder of a row on a task, trained through the pipeline (finished stages are skipped)."""
    from fardp.pipeline import JobSpec, StageHooks, run_pipeline

    if shared_run(method):
        return root / shared_run(method)
    run = root / method
    row, method = method, base_method(method)
    overrides = list(overrides) + VARIANTS.get(row, (None, []))[1]
    link(demos, run / "demos" / "demos.zarr")
    if row == method and stage1_of(method):
        link(root / stage1_of(method) / "stage1", run / "stage1")  # the same Stage 1 network that method trained
    t0 = time.perf_counter()
    last = {}
    hooks = StageHooks(on_metrics=lambda m: last.update(m))
    run_pipeline(JobSpec(task=task, method=method, preset=preset, overrides=overrides, stages=stages), run, hooks)
    log(f"{task} {row}: trained in {time.perf_counter() - t0:.0f} s (last loss {last.get('loss', float('nan')):.4f})")
    return run


def task_demos(task: str, root: Path, cfg, episodes: int) -> Path:
    """The task's demos, shared by every method's run: recorded once with the run's ``demos.*`` and sim
    settings (lanes per layout included), then reused."""
    from benchmarks.sim_demos import record_demos
    from fardp.eval.evaluate import sim_config_for

    demos = root / "demos.zarr"
    root.mkdir(parents=True, exist_ok=True)
    # Two tables started at once on one --out (one per core) would both record into the same partial folder,
    # and one would delete the other's arrays half-way: the first takes the lock and records, the other waits
    # and reuses its demos.
    with open(root / "demos.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not demos.exists():
            t0 = time.perf_counter()
            partial = root / "demos.zarr.partial"  # an interrupted recording is started again, never half-used
            if partial.exists():
                shutil.rmtree(partial)
            record_demos(task, partial, episodes, sim_config_for(cfg.sim, cfg.model.obs), seed=cfg.demos.seed,
                         demos_cfg=cfg.demos)
            partial.rename(demos)
            log(f"{task}: demos in {time.perf_counter() - t0:.0f} s")
    return demos


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--preset", default="cpu-small", help="config preset for every method [cpu-small]")
    p.add_argument("--protocol", choices=["v1", "v2"], default="v1",
                   help="v2: latency profile, final seed block, demos hash, per-trial JSONL (docs/protocol.md); "
                        "v1: the older k/n files [v1]")
    p.add_argument("--trials", type=int, default=20, help="trials per method and task [20]")
    p.add_argument("--tasks", nargs="+", default=list(TASK_NAMES), choices=TASK_NAMES)
    p.add_argument("--methods", nargs="+", default=None, metavar="ROW",
                   help=f"subset of rows [all of the tables]: {', '.join(all_rows())}")
    p.add_argument("--demos", type=int, default=None, help="demo episodes per task [the preset's demos.episodes]")
    p.add_argument("--block", choices=sorted(BLOCKS), default=None,
                   help="seed block of the evaluation [v2: final, v1: development]")
    p.add_argument("--seed-start", type=int, default=None, help="first evaluation seed [the block's first]")
    p.add_argument("--latency", default=None,
                   help="'measured', 'profile', seconds, or 'preset' (the preset's eval.latency) [v2: profile, v1: preset]")
    p.add_argument("--out", default="runs/paper_tables", help="benchmark folder [runs/paper_tables]")
    p.add_argument("--results", default=None, help="results file to merge into [OUT/results.json]")
    p.add_argument("--redo", action="store_true", help="train and evaluate rows the results file already has")
    p.add_argument("--print-only", action="store_true", help="print the tables of the results file and stop")
    p.add_argument("--verdicts", action="store_true",
                   help="with --print-only: a verdict (supported / contradicted / undecided) per claim of the paper")
    p.add_argument("--weights", default=None, metavar="DIR",
                   help="v2: export FA-RDP and ImplicitRDP to DIR/<task>/<row>/ after training and evaluate those "
                        "rows (and HF alone, HF-distilled alone) from the exported float16 weights; 'none' to "
                        "evaluate the runs [v2: benchmarks/checkpoints, v1: none]")
    p.add_argument("--stage1-from", default=None, metavar="DIR",
                   help="start each task's FA-RDP run from the Stage 1 committed under DIR/<task>/fardp/ or "
                        "DIR/<task>/fardp_stage1/ (another session's; see benchmarks/committed_policies.py)")
    p.add_argument("--resume-from", default=None, metavar="DIR",
                   help="resume each row's unfinished training from its hand-over under DIR/<task>/<row>/ (another "
                        "session's; see benchmarks/training_handover.py), and remove the hand-over once it finishes")
    p.add_argument("--calibrate", action=argparse.BooleanOptionalAction, default=None,
                   help="sweep the tau of each FA-RDP row on the calibration block (20000+) before it is "
                        "evaluated [v2: on, v1: off]")
    p.add_argument("--calib-taus", default="1.5,2.5,3.5,5,8", help="thresholds swept [1.5,2.5,3.5,5,8]")
    p.add_argument("--calib-trials", type=int, default=60, help="calibration trials per tau [60]")
    p.add_argument("--task-override", action="append", nargs=2, default=[], metavar=("TASK", "KEY=VALUE"),
                   help="an override for every row of one task only (repeatable), recorded per task in the results "
                        "file: a data setting that belongs to a task, e.g. dual_box_flip data.end_at_retract=true")
    p.add_argument("--adopt-from", action="append", default=[], metavar="FILE",
                   help="carry the wanted rows of another results file into this one where they were made under "
                        "exactly this file's protocol (config, demos, seeds, latency profile), instead of making "
                        "them again; rows that differ are named and left (repeatable)")
    p.add_argument("overrides", nargs="*", metavar="key=value", help="config overrides for every method")
    args = p.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    out = Path(args.out)
    results_path = Path(args.results) if args.results else out / "results.json"
    if args.print_only:  # whatever protocol the file was recorded under: it is printed with its tables
        if not results_path.exists():
            raise SystemExit(f"{results_path}: no such results file")
        store = ResultsFile.read(results_path)
        d = store.data
        print(f"{results_path}: protocol {d.get('protocol', 'v1')}, preset {d.get('preset')}, {d.get('trials')} trials, "
              f"overrides {' '.join(d.get('overrides') or []) or '(none)'}"
              + "".join(f", {t} also {' '.join(o)}" for t, o in (d.get("task_overrides") or {}).items())
              + (f", seeds {d['block']} block, latency {d.get('latency')}" if d.get("block") else ""))
        print(format_tables(store.results, args.tasks))
        if args.verdicts:
            print(format_verdicts(store, args.tasks))
        return 0
    if args.verdicts:
        raise SystemExit("--verdicts goes with --print-only (verdicts are read off a results file)")
    unknown = sorted(set(args.methods or []) - set(all_rows()))
    if unknown:
        raise SystemExit(f"unknown row(s) {', '.join(unknown)}; rows: {', '.join(all_rows())}")
    v2 = args.protocol == "v2"
    block = BLOCKS[args.block or ("final" if v2 else "development")]
    if v2 and block.name != "final":  # a final table is made on the final block and on nothing else
        raise SystemExit(f"protocol v2 tables take their seeds from the final block ({FINAL.start}.."
                         f"{FINAL.stop - 1}), not the {block.name} block: choose settings there, report here")
    try:
        seeds = block.seeds(args.trials, args.seed_start)
    except ValueError as e:
        raise SystemExit(f"--trials/--seed-start: {e}") from None
    latency_arg = args.latency or ("profile" if v2 else "preset")
    head_extra = {"protocol": "v2", "block": block.name, "latency": latency_arg} if v2 else {}
    per_task = task_overrides(args.task_override)
    if per_task:
        head_extra["task_overrides"] = {t: protocol_overrides(o) for t, o in per_task.items()}
    store = ResultsFile.open(results_path, args.preset, args.trials, args.overrides, **head_extra)

    def row_overrides(task: str, row: str) -> list[str]:
        return overrides_of_row(args.overrides, per_task, task, row)

    from fardp.config import to_dict
    from fardp.data.episodes import dataset_hash
    from fardp.eval.evaluate import evaluate, sim_config_for, summarize
    from fardp.eval.latency import LatencyProfile, parse_latency
    from fardp.eval.trial_rows import trial_row, write_cell
    from fardp.experiment import load_experiment
    from fardp.policies.registry import build_policy, runtime_options

    from benchmarks import committed_policies as committed
    from benchmarks import training_handover as handover
    from fardp.commands.calibrate import parse_taus
    from fardp.seeds import CALIBRATION

    weights = args.weights if args.weights is not None else (str(REPO / "benchmarks" / "checkpoints") if v2 else None)
    weights = None if weights in (None, "none") else Path(weights)
    calibrating = args.calibrate if args.calibrate is not None else v2
    calib_taus = parse_taus(args.calib_taus, "--calib-taus")
    calib_seeds = CALIBRATION.seeds(args.calib_trials)
    cfg = load_experiment(args.preset, args.overrides)
    latency = cfg.eval.latency_spec() if latency_arg == "preset" else parse_latency(latency_arg)
    profile = LatencyProfile.load(cfg.eval.latency_profile or None) if latency == "profile" else None
    wanted = args.methods or all_rows()
    for source in args.adopt_from:
        adopt_rows(store, Path(source), args.tasks, wanted, row_overrides, args.preset,
                   profile.sha256() if profile else None)
    bases = base_runs(all_rows())  # first, trained only as far as the wanted rows need (hf_*/consistency: FA-RDP)
    order = bases + [m for m in wanted if m not in bases]
    t_all = time.perf_counter()
    for task in args.tasks:
        todo = [m for m in wanted if args.redo or not store.has(m, task)]
        if not todo:
            log(f"{task}: every wanted row is in {results_path} already (--redo to run them again)")
            continue
        root = out / task
        task_cfg = load_experiment(args.preset, row_overrides(task, ""))
        demos = task_demos(task, root, task_cfg, args.demos or task_cfg.demos.episodes)
        demos_hash = dataset_hash(demos)
        if v2:
            store.check_demos(task, demos_hash)  # every row of a task's table trains on the same demos
        for method in order:
            stages = stages_needed(method, todo) if method in bases else TRAIN_STAGES
            if method not in todo and not (method in bases and stages):
                continue
            t_train = time.perf_counter()
            row_cfg = load_experiment(args.preset, row_overrides(task, method))
            resumed = None
            if args.resume_from:  # before --stage1-from: a hand-over is this row's own training, part-way
                resumed = handover.restore(root / method, Path(args.resume_from), task, method, demos_hash,
                                           to_dict(row_cfg))
                if resumed is not None:
                    log(f"{task} {method}: {handover.describe(resumed)}, from the hand-over trained at "
                        f"{resumed['commit']}")
            if method == committed.STAGE1_OWNER and args.stage1_from and not (resumed and resumed["stage"] == "stage1"):
                src = committed.seed_stage1(root / method, Path(args.stage1_from), task, demos_hash)
                if src is not None:
                    log(f"{task} {method}: Stage 1 from the committed weights in {src}")
            if method == committed.STAGE1_OWNER and weights is not None and "stage1" in stages:
                run = train_method(method, task, root, demos, args.preset, row_overrides(task, ""), ["stage1"])
                committed.hand_over_stage1(run, weights, task, demos_hash)  # survives the session
            run = train_method(method, task, root, demos, args.preset, row_overrides(task, ""), stages)
            train_s = time.perf_counter() - t_train
            if args.resume_from and handover.retire(run, Path(args.resume_from), task, method):
                log(f"{task} {method}: the hand-over is finished and removed from {args.resume_from}")
            if method not in todo:
                continue
            t0 = time.perf_counter()
            calibration = None
            if calibrating and "tau" in runtime_options(base_method(method)):
                calibration = committed.calibrate(run, task, calib_taus, calib_seeds, latency)
                log(f"{task} {method}: tau {calibration['tau']} from {len(calib_seeds)} calibration trials per tau "
                    + " ".join(f"{r['tau']}:{r['k']}/{r['n']}" for r in calibration["sweep"]))
            policy_dir = policy_source(method, run, weights, task, args.redo, latency)
            recs = evaluate(lambda: build_policy(base_method(method), policy_dir, row_cfg), task, seeds,  # noqa: B023
                            sim_config_for(cfg.sim, cfg.model.obs), latency, method=method,
                            out_dir=root / "trials" / method, progress=False, profile_method=base_method(method),
                            latency_profile=cfg.eval.latency_profile or None)
            s = summarize(recs)
            s["latency_charged_median_ms"] = s["latency_median_ms"]
            if not v2:  # v1 files kept the wall clock of act() as their median step
                s["latency_median_ms"] = s["latency_measured_median_ms"]
            s.update(latency_model=None if latency == "measured" else latency, seeds=[seeds[0], seeds[-1]],
                     block=block.name, commit=git_commit(), finished=time.strftime("%Y-%m-%d %H:%M"),
                     demos_hash=demos_hash, tau=recs[0].info.get("tau") if recs else None,
                     train_s=round(train_s, 1), eval_s=round(time.perf_counter() - t0, 1))
            if resumed is not None:  # part of this row's training ran in an earlier session, at that commit
                s["resumed"] = {k: resumed[k] for k in ("stage", "step", "commit")}
            if calibration is not None:
                s["calibration"] = {"taus": calibration["taus"], "seeds": [calib_seeds[0], calib_seeds[-1]],
                                    "sweep": [{k: r[k] for k in ("tau", "k", "n", "h_share")}
                                              for r in calibration["sweep"]]}
            if policy_dir != run:
                s["policy"] = str(policy_dir.relative_to(REPO)) if policy_dir.is_relative_to(REPO) else str(policy_dir)
            if v2:
                header = {"task": task, "method": method, "registered_method": base_method(method),
                          "protocol": "v2", "block": block.name, "seeds": [seeds[0], seeds[-1]],
                          "latency": latency_arg, "latency_profile_sha256": profile.sha256() if profile else None,
                          "demos_hash": demos_hash, "commit": git_commit(), "preset": args.preset,
                          "overrides": row_overrides(task, method),
                          "config": to_dict(row_cfg), "policy": s.get("policy"), "tau": s.get("tau"),
                          "calibration": s.get("calibration"), "resumed": s.get("resumed")}
                s["trials_file"] = store.write_trials(task, method, header, [trial_row(r, method) for r in recs])
            store.put(method, task, s)  # written now: an interrupted run keeps every finished row
            log(f"{task} {method}: {s['k']}/{s['n']} in {time.perf_counter() - t0:.0f} s, median step "
                f"{s['latency_charged_median_ms']:.1f} ms charged, {s['latency_measured_median_ms']:.1f} ms measured")
    print(format_tables(store.results, args.tasks))
    log(f"total {time.perf_counter() - t_all:.0f} s; results in {results_path}")
    return 0


def policy_source(row: str, run: Path, weights: Path | None, task: str, redo: bool, latency=None) -> Path:
    """What a row is evaluated from: the committed weights folder of the run it is evaluated from (FA-RDP's for
    HF alone and HF-distilled alone), exported now if needed, or the run itself (no --weights, or a row whose
    weights are not committed). ``latency``: the cells' latency model, recorded in the folder's manifest so
    that ``fardp eval --policy`` on it charges the same by default."""
    from benchmarks import committed_policies as committed

    owner = shared_run(base_method(row)) or row
    if weights is None or owner not in committed.COMMITTED_ROWS:
        return run
    dest = committed.export(run, committed.folder(weights, task, owner), base_method(owner), redo=redo,
                           eval_latency=latency)
    if owner == committed.STAGE1_OWNER:
        committed.retire_handover(weights, task)
    return dest


def git_commit() -> str | None:
    import subprocess

    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              cwd=Path(__file__).parent, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def task_overrides(pairs) -> dict[str, list[str]]:
    """``--task-override TASK KEY=VALUE`` pairs as task -> overrides, checked (a known task, a key=value)."""
    out: dict[str, list[str]] = {}
    for task, override in pairs:
        if task not in TASK_NAMES:
            raise SystemExit(f"--task-override: unknown task {task!r}; tasks: {', '.join(TASK_NAMES)}")
        if "=" not in override:
            raise SystemExit(f"--task-override {task} {override!r}: expected KEY=VALUE")
        out.setdefault(task, []).append(override)
    return dict(sorted(out.items()))


def overrides_of_row(overrides: list[str], per_task: dict[str, list[str]], task: str, row: str) -> list[str]:
    """A row's overrides: the file's list, then its task's, then its variant's (each later one wins)."""
    return list(overrides) + per_task.get(task, []) + VARIANTS.get(row, (None, []))[1]


def adopt_rows(store: "ResultsFile", source: Path, tasks, wanted, row_overrides, preset: str,
               profile_sha: str | None) -> list[tuple[str, str]]:
    """Carry rows of another results file into ``store`` where they were made under exactly its protocol.

    A row is taken only if the source file has the same preset, trials, seed block and latency model, the row
    keeps its per-trial file, its trials ran under the same latency profile on the same demos as the task's rows
    here, and its stored config, read by today's code, equals the one this file's lists give the row (thread and
    worker counts aside). The row keeps its own commit and trials file, and records where it came from. Rows that
    differ are named with the reason and left out; rows ``store`` has already are left alone."""
    from fardp.eval.trial_rows import read_cell

    if not source.exists():
        raise SystemExit(f"--adopt-from {source}: no such results file")
    src = ResultsFile.read(source)
    for key in ("preset", "trials", "protocol", "block", "latency"):
        if src.data.get(key) != store.data.get(key):
            raise SystemExit(f"--adopt-from {source}: its {key} is {src.data.get(key)!r}, this file's "
                             f"{store.data.get(key)!r}")
    taken = []
    for method, by_task in src.results.items():
        for task, row in by_task.items():
            if task not in tasks or method not in wanted or store.has(method, task):
                continue
            trials = source.parent / row["trials_file"] if row.get("trials_file") else None
            header = read_cell(trials)[0] if trials is not None and trials.exists() else None
            why = _adoption_refusal(store, task, header, row_overrides(task, method), preset, profile_sha)
            if why:
                log(f"{task} {method}: not taken from {source} ({why})")
                continue
            store.check_demos(task, header["demos_hash"])
            rel = os.path.relpath(trials, store.path.parent)
            store.put(method, task, {**row, "trials_file": rel, "adopted_from": os.path.relpath(source, store.path.parent)})
            taken.append((method, task))
            log(f"{task} {method}: {row['k']}/{row['n']} taken from {source} (made at {row.get('commit')})")
    return taken


def _adoption_refusal(store: "ResultsFile", task: str, header: dict | None, overrides: list[str], preset: str,
                      profile_sha: str | None) -> str | None:
    """Why a row whose per-trial file has ``header`` is not one of ``store``'s rows of ``task``; None if it is."""
    from benchmarks.training_handover import HandoverConflict, config_differences, resolved
    from fardp.config import to_dict
    from fardp.experiment import load_experiment

    if header is None:
        return "it keeps no per-trial file"
    if header.get("latency_profile_sha256") != profile_sha:
        return "its trials ran under another latency profile"
    known = store.data.get("demos", {}).get(task)
    if known is not None and header.get("demos_hash") != known:
        return f"it was trained on demos {str(header.get('demos_hash'))[:12]}, this task's are {known[:12]}"
    try:
        diff = config_differences(resolved(header["config"], "its stored config"),
                                  to_dict(load_experiment(preset, overrides)))
    except HandoverConflict as e:
        return str(e)
    return "its config differs in " + ", ".join(diff) if diff else None


def protocol_overrides(overrides: list[str]) -> list[str]:
    """The overrides that change what is measured: thread and demo-worker counts only change how fast (one
    core per run when two share a machine), so rows trained with different ones belong in one table."""
    return [o for o in overrides if not _speed_only(o.split("=", 1)[0])]


def _speed_only(key: str) -> bool:
    return matches(key.strip(), SPEED_ONLY_KEYS)  # the config key's list: threads, workers, device, intervals


class ResultsFile:
    """method -> task -> summary, for one preset, trial count and override list; merged and saved per row."""

    def __init__(self, path: Path, data: dict):
        self.path, self.data = path, data

    @property
    def results(self) -> dict:
        return self.data["results"]

    @classmethod
    def open(cls, path: Path, preset: str, trials: int, overrides: list[str], **protocol) -> "ResultsFile":
        """``protocol``: v2's extra header fields (protocol, block, latency); a v1 file has none."""
        head = {"preset": preset, "trials": trials, "overrides": protocol_overrides(overrides), **protocol}
        if not path.exists():
            return cls(path, {**head, "results": {}})
        store = cls.read(path)
        keys = list(head) + [k for k in ("task_overrides",) if k in store.data and k not in head]
        theirs = {k: store.data.get(k) for k in keys}
        head = {k: head.get(k) for k in keys}
        if theirs != head:  # rows of another protocol would make one table of incomparable numbers
            raise SystemExit(f"{path} holds results for {theirs}, not {head}: pass another --results file")
        return store

    @classmethod
    def read(cls, path: Path) -> "ResultsFile":
        """An existing results file as it is, whatever its protocol."""
        return cls(path, json.loads(path.read_text()))

    def check_demos(self, task: str, demos_hash: str) -> None:
        """The first row of a task records its demos' hash; a later row trained on other demos is refused."""
        known = self.data.setdefault("demos", {}).get(task)
        if known is not None and known != demos_hash:
            raise SystemExit(f"{self.path}: the {task} rows were made on demos {known[:12]}, these are "
                             f"{demos_hash[:12]}: one table, one demo set (use the same --out, or another --results)")
        self.data["demos"][task] = demos_hash

    @property
    def trials_dir(self) -> Path:
        return self.path.with_suffix("")  # results.json -> results/<task>/<row>.jsonl

    def write_trials(self, task: str, method: str, header: dict, rows: list[dict]) -> str:
        """Write a cell's per-trial JSONL beside the results file; returns its path relative to the file."""
        from fardp.eval.trial_rows import write_cell

        path = write_cell(self.trials_dir / task / f"{method}.jsonl", header, rows)
        return str(path.relative_to(self.path.parent))

    def cells(self, tasks: list[str]) -> dict:
        """(row, task) -> fardp.eval.verdicts.Cell, with the per-trial rows where the file has them."""
        from fardp.eval.trial_rows import read_cell
        from fardp.eval.verdicts import Cell

        out = {}
        for method, by_task in self.results.items():
            for task, s in by_task.items():
                if task not in tasks:
                    continue
                rows = None
                if s.get("trials_file") and (self.path.parent / s["trials_file"]).exists():
                    rows = read_cell(self.path.parent / s["trials_file"])[1]
                out[(method, task)] = Cell(k=s["k"], n=s["n"], lanes=s.get("lanes") or {}, rows=rows)
        return out

    def has(self, method: str, task: str) -> bool:
        return task in self.results.get(method, {})

    def put(self, method: str, task: str, summary: dict) -> None:
        """Add a row and write the file at once. Under a lock, the rows and demo hashes that another process
        wrote to the file since it was opened are merged in first: two runs (one per core) can share a file."""
        import fcntl

        self.path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.path.with_suffix(".lock"), "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if self.path.exists():
                disk = json.loads(self.path.read_text())
                for m, by_task in disk.get("results", {}).items():
                    for t, row in by_task.items():
                        self.results.setdefault(m, {}).setdefault(t, row)
                for t, h in disk.get("demos", {}).items():
                    self.data.setdefault("demos", {}).setdefault(t, h)
            self.results.setdefault(method, {})[task] = summary
            tmp = self.path.with_suffix(f".tmp-{os.getpid()}")
            tmp.write_text(json.dumps(self.data, indent=1))
            tmp.replace(self.path)


def format_tables(results: dict, tasks: list[str]) -> str:
    from fardp.eval.stats import wilson

    lines, shown = [], set()
    for title, methods in TABLES.items():
        rows = [m for m in methods if m in results]
        if not rows or set(rows) <= shown:  # a table of rows already printed adds nothing (e.g. no ablations yet)
            continue
        shown |= set(rows)
        head = f"{'Method':<40}" + "".join(f"{TASK_COLUMNS[t]:>22}" for t in tasks) + f"{'Avg.':>8}{'median step':>14}"
        lines += ["", title, head, "-" * len(head)]
        for m in rows:
            cells, k_all, n_all, lat, partial = [], 0, 0, [], ""
            for t in tasks:
                s = results[m].get(t)
                if s is None:  # the row pools fewer tasks than its neighbours: its Avg. is marked, not compared
                    cells.append(f"{'-':>22}")
                    partial = "*"
                    continue
                lo, hi = wilson(s["k"], s["n"])
                cells.append(f"{s['k']:>3}/{s['n']:<3} [{100 * lo:3.0f}-{100 * hi:3.0f}%]".rjust(22))
                k_all, n_all = k_all + s["k"], n_all + s["n"]
                med = s.get("latency_charged_median_ms", s.get("latency_median_ms"))
                if med is not None:  # rows written by hand may lack it
                    lat.append(med)
            avg = f"{100 * k_all / n_all:.1f}%{partial}" if n_all else "-"
            lat_s = f"{sum(lat) / len(lat):.1f} ms" if lat else "-"
            lines.append(f"{LABELS[m]:<40}" + "".join(cells) + f"{avg:>8}{lat_s:>14}")
    lines.append("\ncells: successes/trials [Wilson 95% interval]; Avg.: pooled over tasks (* over only the tasks "
                 "the row has, not comparable); median step: median control-step latency as charged (v1 files: the "
                 "measured wall clock of act), averaged over tasks")
    return "\n".join(lines)


def format_verdicts(store: "ResultsFile", tasks: list[str]) -> str:
    """One line per claim of the paper (and the two ablations), from the file's cells."""
    from fardp.eval.tables import verdict_report

    return verdict_report(store.cells(tasks))


if __name__ == "__main__":
    sys.exit(main())
