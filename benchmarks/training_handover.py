"""Hand a training that is still running over to the next session, and resume it there exactly.

Run folders do not survive a session, and on this machine a 10,000-step Stage 1 takes longer than one (1.1 to
1.4 s per step with both cores busy: 3 to 4 hours). So at the end of a session, the latest periodic checkpoint of
every stage still in training is committed, with its optimiser, EMA, LR schedule and RNG state. The next session
puts it back into a new run folder, and the stage's own resume goes on from that step. It is the same resume a
lab worker uses after a crash, so the finished network is the one an uninterrupted run would have made
(``tests/test_training_handover.py`` checks this tensor for tensor).

    # end of a session: what is still training under the campaign's --out
    python benchmarks/training_handover.py save --out /work/runs/retest --commit 61d3a4c
    # next session: the same paper_tables command, plus
    python benchmarks/paper_tables.py --protocol v2 ... --resume-from benchmarks/handover

A hand-over is ``DIR/<task>/<row>/<stage>/<checkpoint>.pt`` plus ``DIR/<task>/<row>/handover.json`` (stage,
step, sha256, the demos' hash and the commit it was trained at). A run on other demos, or under another config
(thread counts aside), is refused it. Once the stage has finished, ``paper_tables`` removes the hand-over.
A checkpoint is about 15 MB (four float32 copies of a 0.9 M-parameter network), so only runs with a stage still
in training are handed over, never finished runs. A run stopped in a later stage (FA-RDP's Stage 3, say) hands
over its finished earlier stages with it, whole (``finished`` in handover.json, each file with its sha256): the
stage in training reads them, and without them the next session would train them again.
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

DEFAULT_ROOT = REPO / "benchmarks" / "handover"
META = "handover.json"
TRAINING_STAGES = ("stage1", "stage2", "stage3")


from fardp.pipeline import stage_done  # noqa: E402
from benchmarks.paper_tables import _speed_only  # noqa: E402  the protocol's rule: thread and worker counts only change speed


class HandoverConflict(SystemExit):
    """A hand-over that does not belong to this run (other demos, other config, a damaged file)."""


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flat(v, key + "."))
        elif not _speed_only(key):
            out[key] = v
    return out


def config_differences(a: dict, b: dict) -> list[str]:
    """Keys (dotted) whose values differ between two stored configs, thread and worker counts aside."""
    fa, fb = _flat(a), _flat(b)
    return sorted(k for k in fa.keys() | fb.keys() if fa.get(k) != fb.get(k))


def resolved(stored: dict, where: str = "the hand-over") -> dict:
    """A checkpoint's stored config read by today's code: keys added since it was written take their defaults.

    New keys come in at the default that keeps the old behaviour, so a hand-over trained before a key existed
    is the same row as a run that leaves the key at its default (and a different one from a run that sets it).
    A key today's code no longer knows raises HandoverConflict, naming it."""
    from fardp.config import ConfigError, to_dict
    from fardp.experiment import config_from_stored

    try:
        return to_dict(config_from_stored(stored))
    except ConfigError as e:
        raise HandoverConflict(f"{where} was trained under a config this code does not read ({e})") from None


def in_training(run: Path) -> tuple[str, Path] | None:
    """(stage, checkpoint) of the stage of ``run`` that has a checkpoint but has not finished, if any. A linked
    stage (another row's Stage 1, shared) belongs to that row and is not handed over from here."""
    for stage in TRAINING_STAGES:
        d = run / stage
        if d.is_symlink() or not d.is_dir() or (d / "DONE.json").exists():
            continue
        cks = sorted(d.glob("*.pt"))
        if len(cks) == 1:
            return stage, cks[0]
    return None


def finished_before(run: Path, stage: str | None) -> list[str]:
    """The run's own finished training stages before ``stage`` (all of them for None; a linked one belongs to
    another row)."""
    before = TRAINING_STAGES if stage is None else TRAINING_STAGES[:TRAINING_STAGES.index(stage)]
    return [s for s in before if not (run / s).is_symlink() and stage_done(run, s) is not None]


def _copy_stage(src: Path, dst: Path) -> dict[str, str]:
    """Copy a finished stage's files; returns {file name: sha256}."""
    from fardp.rundir import sha256

    dst.mkdir(parents=True)
    files = {}
    for f in sorted(p for p in src.iterdir() if p.is_file() and not p.name.startswith(".")):
        shutil.copy2(f, dst / f.name)
        files[f.name] = sha256(dst / f.name)
    return files


def trained_through(run: Path) -> bool:
    """Every training stage of the run has finished (its own, linked or skipped): what is left is evaluation."""
    return all(stage_done(run, s) is not None for s in TRAINING_STAGES)


def evaluated_rows(results: Path | None) -> set[tuple[str, str]] | None:
    """(task, row) of every cell in a paper_tables results file; None without one."""
    if results is None:
        return None
    cells = json.loads(Path(results).read_text()).get("results", {}) if Path(results).exists() else {}
    return {(task, row) for row, by_task in cells.items() for task in by_task}


def save(out: Path, dest: Path = DEFAULT_ROOT, commit: str | None = None,
         evaluated: set[tuple[str, str]] | None = None) -> list[dict]:
    """Copy every unfinished training stage under a paper_tables ``--out`` folder to ``dest``; returns the
    hand-overs written (an older hand-over of the same row is replaced). ``evaluated``: the (task, row) cells the
    campaign's results file holds (:func:`evaluated_rows`). When given, a run trained through whose row is not
    among them (stopped in its tau sweep or its cell) is handed over too, its finished stages only
    (``stage`` null): the next session evaluates it without training it again."""
    from fardp.data.episodes import dataset_hash
    from fardp.rundir import load, sha256

    written = []
    for task_dir in sorted(p for p in Path(out).iterdir() if (p / "demos.zarr").exists()):
        demos_hash = None
        for run in sorted(p for p in task_dir.iterdir() if p.is_dir() and not p.is_symlink()):
            found = in_training(run)
            unevaluated = (found is None and evaluated is not None and trained_through(run)
                           and (task_dir.name, run.name) not in evaluated and finished_before(run, None))
            if found is None and not unevaluated:
                continue
            stage, ck = found or (None, None)
            demos_hash = demos_hash or dataset_hash(task_dir / "demos.zarr")
            target = Path(dest) / task_dir.name / run.name
            if target.exists():
                shutil.rmtree(target)
            finished = [{"stage": done, "files": _copy_stage(run / done, target / done)}
                        for done in finished_before(run, stage)]
            meta = {"task": task_dir.name, "row": run.name, "stage": None, "file": None, "step": None,
                    "sha256": None}
            if ck is not None:
                (target / stage).mkdir(parents=True)
                shutil.copy2(ck, target / stage / ck.name)
                meta = {**meta, "stage": stage, "file": f"{stage}/{ck.name}", "step": int(load(ck)["state"]["step"]),
                        "sha256": sha256(target / stage / ck.name)}
            meta = {**meta, "finished": finished,
                    "demos_hash": demos_hash, "commit": commit, "saved": time.strftime("%Y-%m-%d %H:%M")}
            (target / META).write_text(json.dumps(meta, indent=1) + "\n")
            written.append(meta)
    return written


def read(root: Path, task: str, row: str) -> dict | None:
    p = Path(root) / task / row / META
    return json.loads(p.read_text()) if p.exists() else None


def restore(run: Path, root: Path, task: str, row: str, demos_hash: str, config: dict) -> dict | None:
    """Put the hand-over of (task, row) into ``run`` so that its stage resumes from it. ``config``: the row's
    resolved config as a dict (``fardp.config.to_dict``). Returns the hand-over's metadata, or None when there
    is none, or the run has that stage's checkpoint already (it is as far, or further)."""
    from fardp.rundir import sha256

    meta = read(root, task, row)
    if meta is None:
        return None
    where = f"{Path(root) / task / row}"
    src = None
    if meta["stage"] is not None:  # else the row was trained through: only its finished stages travel
        stage_dir = Path(run) / meta["stage"]
        if (stage_dir / "DONE.json").exists() or any(stage_dir.glob("*.pt")):
            return None
        src = Path(root) / task / row / meta["file"]
        if not src.exists() or sha256(src) != meta["sha256"]:
            raise HandoverConflict(f"{where}: {meta['file']} is missing or not the file that was handed over")
    elif all(stage_done(run, d["stage"]) is not None for d in meta["finished"]):
        return None
    if meta["demos_hash"] != demos_hash:
        raise HandoverConflict(f"{where} was trained on demos {meta['demos_hash'][:12]}, this run's are "
                               f"{demos_hash[:12]}: one task, one demo set")
    if src is not None:
        _same_config(src, config, where)
    restore_finished = []
    for done in meta.get("finished", []):  # hand-overs written before finished stages travelled have none
        if stage_done(run, done["stage"]) is not None:
            continue
        files = {name: Path(root) / task / row / done["stage"] / name for name in done["files"]}
        for name, f in files.items():
            if not f.exists() or sha256(f) != done["files"][name]:
                raise HandoverConflict(f"{where}: the finished {done['stage']}'s {name} is missing or not the "
                                       f"file that was handed over")
            if f.suffix == ".pt":
                _same_config(f, config, where)
        restore_finished.append((done["stage"], files))
    for stage, files in restore_finished:  # only once every file has passed: a refused hand-over leaves no trace
        (Path(run) / stage).mkdir(parents=True, exist_ok=True)
        for name, f in sorted(files.items(), key=lambda kv: kv[0] == "DONE.json"):  # DONE.json last
            shutil.copy2(f, Path(run) / stage / name)
    if src is not None:
        stage_dir.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, stage_dir / src.name)
    return meta


def _same_config(ck: Path, config: dict, where: str) -> None:
    from fardp.rundir import load

    differ = config_differences(resolved(load(ck)["config"], where), config)
    if differ:
        raise HandoverConflict(f"{where} was trained under another config ({', '.join(differ[:5])}"
                               f"{' ...' if len(differ) > 5 else ''}): a row is trained under one config")


def retire(run: Path, root: Path, task: str, row: str) -> bool:
    """Remove the hand-over of (task, row) once its stage has finished in ``run``."""
    meta = read(root, task, row)
    stages = [meta["stage"]] if meta and meta["stage"] else [d["stage"] for d in (meta or {}).get("finished", [])]
    if meta is None or not all(stage_done(run, s) is not None for s in stages):
        return False
    shutil.rmtree(Path(root) / task / row)
    if not any((Path(root) / task).iterdir()):
        (Path(root) / task).rmdir()
    return True


def describe(meta: dict) -> str:
    done = [d["stage"] for d in meta.get("finished", [])]
    if meta["stage"] is None:
        return f"trained through ({', '.join(done)} finished), not evaluated"
    return f"{meta['stage']} at step {meta['step']}" + "".join(f", {d} finished" for d in done)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("save", help="hand over every stage still in training under a paper_tables --out folder")
    s.add_argument("--out", required=True, help="the campaign's paper_tables --out folder")
    s.add_argument("--to", default=str(DEFAULT_ROOT), help=f"hand-over folder [{DEFAULT_ROOT.relative_to(REPO)}]")
    s.add_argument("--commit", default=None, help="the commit the runs were trained at [this checkout's]")
    s.add_argument("--results", default=None,
                   help="the campaign's results .json: a run trained through whose row it lacks (stopped in its tau "
                        "sweep or cell) is handed over too, so the next session only evaluates it")
    ls = sub.add_parser("list", help="show the hand-overs in a folder")
    ls.add_argument("--to", default=str(DEFAULT_ROOT), help=f"hand-over folder [{DEFAULT_ROOT.relative_to(REPO)}]")
    args = p.parse_args(argv)
    if args.cmd == "save":
        if not Path(args.out).is_dir():
            raise SystemExit(f"{args.out}: no such folder")
        from benchmarks.paper_tables import git_commit

        written = save(Path(args.out), Path(args.to), args.commit or git_commit(), evaluated_rows(args.results))
        for m in written:
            print(f"{m['task']} {m['row']}: {describe(m)} -> {Path(args.to) / m['task'] / m['row']}")
        if not written:
            print(f"nothing in training under {args.out}")
        return 0
    metas = sorted(Path(args.to).glob(f"*/*/{META}")) if Path(args.to).is_dir() else []
    for path in metas:
        m = json.loads(path.read_text())
        print(f"{m['task']} {m['row']}: {describe(m)}, demos {m['demos_hash'][:12]}, "
              f"commit {m['commit']}, saved {m['saved']}")
    if not metas:
        print(f"no hand-overs in {args.to}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
