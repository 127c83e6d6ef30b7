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
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from fardp.interfaces import TASK_NAMES  # noqa: E402

TABLES = {
    "Table I. Main success rates": ["dp", "rdp", "implicit_rdp", "regression", "fardp"],
    "Table II. Indicator-guided switching": ["hf_distilled", "fardp"],
    "Table III. High-frequency distillation": ["hf_alone", "meanflow", "consistency", "hf_distilled"],
}
LABELS = {"dp": "DP", "rdp": "RDP", "implicit_rdp": "ImplicitRDP", "regression": "Regression Policy w/ Force",
          "fardp": "FA-RDP (Ours)", "hf_alone": "High-frequency alone policy", "meanflow": "MeanFlow Policy",
          "consistency": "Consistency Policy", "hf_distilled": "High-frequency distilled alone policy"}
TASK_COLUMNS = {"dual_box_flip": "Box", "dual_button_press": "Button", "dual_switch_toggle": "Switch"}
# methods evaluated from another method's run folder (no training of their own)
SHARED_RUN = {"hf_alone": "fardp", "hf_distilled": "fardp"}
TRAIN_STAGES = ["stage1", "stage2", "stage3"]


def log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)


def link(src: Path, dst: Path) -> None:
    if not dst.exists():
        dst.parent.mkdir(parents=True, exist_ok=True)
        dst.symlink_to(src.resolve(), target_is_directory=src.is_dir())


class TimedPolicy:
    """Keeps the wall time of every act() call (the control-step latency the harness also charges)."""

    def __init__(self, policy):
        self.policy, self.latencies = policy, []

    def reset(self, seed: int | None = None) -> None:
        self.policy.reset(seed=seed)

    def act(self, obs: dict):
        t0 = time.perf_counter()
        step = self.policy.act(obs)
        self.latencies.append(time.perf_counter() - t0)
        return step


def starts_from_fardp_stage1(method: str) -> bool:
    """A method with a run of its own whose Stage 1 is FA-RDP's network (Consistency distils it), per the
    registry: its run links FA-RDP's Stage 1 instead of training one."""
    from fardp.policies.registry import FARDP_STAGE1, stage_module

    return method != "fardp" and method not in SHARED_RUN and stage_module(method, "stage1") == FARDP_STAGE1


def fardp_stages_needed(todo: list[str]) -> list[str]:
    """The FA-RDP stages a task's wanted rows need: all three for FA-RDP and its hf_* ablations (evaluated from
    its run), only Stage 1 when the rows left merely start from that network, none otherwise."""
    if any(m in todo for m in ("fardp", *SHARED_RUN)):
        return TRAIN_STAGES
    return ["stage1"] if any(starts_from_fardp_stage1(m) for m in todo) else []


def train_method(method: str, task: str, root: Path, demos: Path, preset: str, overrides: list[str],
                 stages: list[str] = TRAIN_STAGES) -> Path:
    """The run folder of a method on a task, trained through the pipeline (finished stages are skipped)."""
    from fardp.pipeline import JobSpec, StageHooks, run_pipeline

    if method in SHARED_RUN:
        return root / SHARED_RUN[method]
    run = root / method
    link(demos, run / "demos" / "demos.zarr")
    if starts_from_fardp_stage1(method):
        link(root / "fardp" / "stage1", run / "stage1")  # the same Stage 1 network FA-RDP starts from
    t0 = time.perf_counter()
    last = {}
    hooks = StageHooks(on_metrics=lambda m: last.update(m))
    run_pipeline(JobSpec(task=task, method=method, preset=preset, overrides=overrides, stages=stages), run, hooks)
    log(f"{task} {method}: trained in {time.perf_counter() - t0:.0f} s (last loss {last.get('loss', float('nan')):.4f})")
    return run


def task_demos(task: str, root: Path, cfg, episodes: int) -> Path:
    """The task's demos, shared by every method's run: recorded once with the run's ``demos.*`` and sim
    settings (lanes per layout included), then reused."""
    from benchmarks.sim_demos import record_demos
    from fardp.eval.evaluate import sim_config_for

    demos = root / "demos.zarr"
    if not demos.exists():
        t0 = time.perf_counter()
        partial = root / "demos.zarr.partial"  # an interrupted recording is started again, never half-used
        if partial.exists():
            import shutil
            shutil.rmtree(partial)
        record_demos(task, partial, episodes, sim_config_for(cfg.sim, cfg.model.obs), seed=cfg.demos.seed,
                     demos_cfg=cfg.demos)
        partial.rename(demos)
        log(f"{task}: demos in {time.perf_counter() - t0:.0f} s")
    return demos


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--preset", default="cpu-small", help="config preset for every method [cpu-small]")
    p.add_argument("--trials", type=int, default=20, help="trials per method and task [20]")
    p.add_argument("--tasks", nargs="+", default=list(TASK_NAMES), choices=TASK_NAMES)
    p.add_argument("--methods", nargs="+", default=None, help="subset of methods [all in the tables]")
    p.add_argument("--demos", type=int, default=None, help="demo episodes per task [the preset's demos.episodes]")
    p.add_argument("--seed-start", type=int, default=10_000, help="first evaluation seed [10000]")
    p.add_argument("--latency", default="preset", help="'measured', seconds, or 'preset' (eval.latency_s) [preset]")
    p.add_argument("--out", default="runs/paper_tables", help="benchmark folder [runs/paper_tables]")
    p.add_argument("--results", default=None, help="results file to merge into [OUT/results.json]")
    p.add_argument("--redo", action="store_true", help="train and evaluate rows the results file already has")
    p.add_argument("--print-only", action="store_true", help="print the tables of the results file and stop")
    p.add_argument("overrides", nargs="*", metavar="key=value", help="config overrides for every method")
    args = p.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    out = Path(args.out)
    results_path = Path(args.results) if args.results else out / "results.json"
    if args.print_only:  # whatever protocol the file was recorded under: it is printed with its tables
        if not results_path.exists():
            raise SystemExit(f"{results_path}: no such results file")
        store = ResultsFile.read(results_path)
        print(f"{results_path}: preset {store.data.get('preset')}, {store.data.get('trials')} trials, "
              f"overrides {' '.join(store.data.get('overrides') or []) or '(none)'}")
        print(format_tables(store.results, args.tasks))
        return 0
    store = ResultsFile.open(results_path, args.preset, args.trials, args.overrides)

    from fardp.eval.evaluate import evaluate, sim_config_for, summarize
    from fardp.experiment import load_experiment
    from fardp.policies.registry import build_policy

    cfg = load_experiment(args.preset, args.overrides)
    latency = cfg.eval.latency_s if args.latency == "preset" else (None if args.latency == "measured" else float(args.latency))
    wanted = args.methods or list(dict.fromkeys(m for ms in TABLES.values() for m in ms))
    order = ["fardp"] + [m for m in wanted if m != "fardp"]  # hf_*/consistency build on FA-RDP's run
    seeds = [args.seed_start + i for i in range(args.trials)]
    t_all = time.perf_counter()
    for task in args.tasks:
        todo = [m for m in wanted if args.redo or not store.has(m, task)]
        if not todo:
            log(f"{task}: every wanted row is in {results_path} already (--redo to run them again)")
            continue
        root = out / task
        demos = task_demos(task, root, cfg, args.demos or cfg.demos.episodes)
        for method in order:
            stages = fardp_stages_needed(todo) if method == "fardp" else TRAIN_STAGES
            if method not in todo and not (method == "fardp" and stages):
                continue
            run = train_method(method, task, root, demos, args.preset, args.overrides, stages)
            if method not in todo:
                continue
            t0 = time.perf_counter()
            timed = TimedPolicy(build_policy(method, run, cfg))
            recs = evaluate(lambda: timed, task, seeds, sim_config_for(cfg.sim, cfg.model.obs),
                            latency, method=method, out_dir=root / "trials" / method, progress=False)
            s = summarize(recs)
            s["latency_median_ms"] = 1e3 * float(np.median(timed.latencies))
            s.update(latency_model=latency, seeds=[seeds[0], seeds[-1]], commit=git_commit(), finished=time.strftime("%Y-%m-%d %H:%M"))
            store.put(method, task, s)  # written now: an interrupted run keeps every finished row
            log(f"{task} {method}: {s['k']}/{s['n']} in {time.perf_counter() - t0:.0f} s, "
                f"median step {s['latency_median_ms']:.1f} ms")
    print(format_tables(store.results, args.tasks))
    log(f"total {time.perf_counter() - t_all:.0f} s; results in {results_path}")
    return 0


def git_commit() -> str | None:
    import subprocess

    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              cwd=Path(__file__).parent, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def protocol_overrides(overrides: list[str]) -> list[str]:
    """The overrides that change what is measured: thread and demo-worker counts only change how fast (one
    core per run when two share a machine), so rows trained with different ones belong in one table."""
    return [o for o in overrides if not _speed_only(o.split("=", 1)[0])]


def _speed_only(key: str) -> bool:
    return key.endswith("threads") or key == "demos.workers"


class ResultsFile:
    """method -> task -> summary, for one preset, trial count and override list; merged and saved per row."""

    def __init__(self, path: Path, data: dict):
        self.path, self.data = path, data

    @property
    def results(self) -> dict:
        return self.data["results"]

    @classmethod
    def open(cls, path: Path, preset: str, trials: int, overrides: list[str]) -> "ResultsFile":
        head = {"preset": preset, "trials": trials, "overrides": protocol_overrides(overrides)}
        if not path.exists():
            return cls(path, {**head, "results": {}})
        store = cls.read(path)
        theirs = {k: store.data.get(k) for k in head}
        if theirs != head:  # rows of another protocol would make one table of incomparable numbers
            raise SystemExit(f"{path} holds results for {theirs}, not {head}: pass another --results file")
        return store

    @classmethod
    def read(cls, path: Path) -> "ResultsFile":
        """An existing results file as it is, whatever its protocol."""
        return cls(path, json.loads(path.read_text()))

    def has(self, method: str, task: str) -> bool:
        return task in self.results.get(method, {})

    def put(self, method: str, task: str, summary: dict) -> None:
        self.results.setdefault(method, {})[task] = summary
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_suffix(".tmp")
        tmp.write_text(json.dumps(self.data, indent=1))
        tmp.replace(self.path)


def format_tables(results: dict, tasks: list[str]) -> str:
    from fardp.eval.stats import wilson

    lines = []
    for title, methods in TABLES.items():
        rows = [m for m in methods if m in results]
        if not rows:
            continue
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
                if s.get("latency_median_ms") is not None:  # rows written by hand may lack it
                    lat.append(s["latency_median_ms"])
            avg = f"{100 * k_all / n_all:.1f}%{partial}" if n_all else "-"
            lat_s = f"{sum(lat) / len(lat):.1f} ms" if lat else "-"
            lines.append(f"{LABELS[m]:<40}" + "".join(cells) + f"{avg:>8}{lat_s:>14}")
    lines.append("\ncells: successes/trials [Wilson 95% interval]; Avg.: pooled over tasks (* over only the tasks "
                 "the row has, not comparable); median step: median control-step (act) latency, averaged over tasks")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
