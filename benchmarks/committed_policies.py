"""The re-test's committed policies, as ``paper_tables.py --protocol v2 --weights DIR`` makes and uses them.

- **Export, then evaluate the export.** After a row in :data:`COMMITTED_ROWS` is trained (and, for FA-RDP, its τ
  calibrated), its weights folder ``DIR/<task>/<row>/`` is written by :func:`fardp.policies.weights_export.
  export_weights`, and the row is evaluated from that folder, not from the run. The rows evaluated from FA-RDP's
  run (HF alone, HF-distilled alone) are evaluated from FA-RDP's folder too. So a cell's trials are those of the
  committed float16 weights, and ``fardp eval --policy DIR/<task>/<row>`` reproduces them trial for trial.
- **τ on the calibration block, from the same weights.** FA-RDP's threshold is swept on a scratch export of the
  run (the same float16 weights), on seeds 20000+, and written to the run's ``calibration.json`` before the final
  export copies it into the folder (and its manifest).
- **A committed Stage 1 before the rest.** One Transformer Stage 1 takes hours, and a run folder may not outlive
  the machine it ran on. When FA-RDP's Stage 1 finishes, its weights go to ``DIR/<task>/fardp_stage1/`` (float16
  EMA, the same tensors the final folder will hold). A later run passes ``--stage1-from DIR``: the task's FA-RDP
  run starts from those weights (its Stage 1 is marked done), so every row that builds on FA-RDP's Stage 1, on
  any machine, sees the same network. Once FA-RDP's own folder is written, the Stage 1 folder is superseded (its
  stage1 is the same tensors) and removed, to keep the committed policies within their budget.
"""
from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path

from fardp.vocabulary.runtime import CALIBRATION_FILE  # the run's tau, copied into the folder by the export
from fardp.rundir import read_manifest

COMMITTED_ROWS = ("fardp", "implicit_rdp")  # issue 21: FA-RDP (all three stages) and ImplicitRDP per task
STAGE1_OWNER = COMMITTED_ROWS[0]  # the row whose Stage 1 is committed on its own, for a later run to start from
HANDOVER = "fardp_stage1"  # DIR/<task>/fardp_stage1/: FA-RDP's Stage 1 alone, for a later run to start from
DEMOS_FILE = "demos.json"  # beside that folder's manifest: the sha256 of the demos its Stage 1 was trained on
HANDOVER_METHOD = "hf_alone"  # the registered method whose policy loads Stage 1 alone (stage1/stage1.pt)


class WeightsConflict(SystemExit):
    """A committed folder holds the weights of another run: it is never overwritten silently."""


def folder(root: Path, task: str, row: str) -> Path:
    return Path(root) / task / row


def _run_sources(run: Path, method: str) -> dict:
    from fardp.policies.registry import policy_files
    from fardp.rundir import RunDir, sha256

    out = {}
    for rel in policy_files(method):
        stage, name = rel.split("/", 1)
        p = RunDir(run).find_optional(stage, name)
        out[rel] = sha256(p) if p is not None else None
    return out


def export(run: Path, dest: Path, method: str, redo: bool = False, eval_latency=None) -> Path:
    """``dest`` holding ``run``'s weights of ``method``: written, or kept when it already holds exactly these
    checkpoints (same source sha256s) and the run's calibration. The same weights with another calibration are
    written again; a folder of other weights is refused unless ``redo``. ``eval_latency``: the latency model the
    folder's cells are charged under, recorded in its manifest (``fardp eval --policy`` defaults to it)."""
    from fardp.eval.latency import parse_latency
    from fardp.policies.weights_export import EVAL_LATENCY, export_weights, record_eval_latency

    if eval_latency is not None:
        parse_latency(eval_latency)  # a bad value fails before anything is written
    have = read_manifest(dest)
    if have is not None:
        same = have.get("method") == method and have.get("source", {}).get("checkpoints") == _run_sources(run, method)
        if same and have.get("files", {}).get(CALIBRATION_FILE) == _calibration_sha(run):
            if eval_latency is not None and have.get(EVAL_LATENCY) != eval_latency:
                record_eval_latency(dest, eval_latency)
            return dest
        if not (same or redo):
            raise WeightsConflict(f"{dest} holds weights of another run ({have.get('source', {}).get('run')}): "
                                  "move it away, or pass --redo to replace it")
        shutil.rmtree(dest)
    elif dest.exists() and any(dest.iterdir()):
        raise WeightsConflict(f"{dest} exists, is not empty and is not a weights folder")
    export_weights(run, dest, method, eval_latency=eval_latency)
    return dest


def _calibration_sha(run: Path) -> str | None:
    from fardp.rundir import sha256

    p = Path(run) / CALIBRATION_FILE
    return sha256(p) if p.exists() else None


def calibrate(run: Path, task: str, taus: list[float], seeds: list[int], latency) -> dict:
    """τ for FA-RDP's run, swept on a scratch export of its float16 weights (what the cells evaluate), written
    to ``run/calibration.json``. The thresholds the run's calibration already measured, on the same seeds and
    the same weights, are kept and only the others are swept (the trials are seeded and charged from the
    profile, so a threshold swept again gives the same row)."""
    from fardp.commands.calibrate import sweep, write_calibration
    from fardp.policies.weights_export import export_weights

    path = Path(run) / CALIBRATION_FILE
    sources = _run_sources(run, "fardp")
    known = {r["tau"]: r for r in _reusable_sweep(run, task, seeds, sources)}
    missing = [t for t in taus if t not in known]
    if not missing:
        have = json.loads(path.read_text())
        if have.get("taus") == taus:
            return have
    if missing:
        with tempfile.TemporaryDirectory(prefix="fardp-calib-") as tmp:
            scratch = Path(tmp) / "weights"
            path.unlink(missing_ok=True)  # the scratch export must not carry an old τ
            export_weights(run, scratch, "fardp")
            known.update((r["tau"], r) for r in sweep(scratch, task, missing, seeds, latency, progress=False))
    return write_calibration(run, task, taus, seeds, [known[t] for t in taus], weights="float16", sources=sources,
                             reused=sorted(set(taus) - set(missing)))


def _reusable_sweep(run: Path, task: str, seeds: list[int], sources: dict) -> list[dict]:
    """The rows of the run's calibration that were measured on these seeds from these weights: the checkpoints'
    sha256s it recorded match, or (a file written before it recorded them) it is newer than every checkpoint."""
    from fardp.rundir import RunDir

    path = Path(run) / CALIBRATION_FILE
    if not path.exists():
        return []
    have = json.loads(path.read_text())
    if have.get("seeds") != seeds or have.get("weights") != "float16" or have.get("task") != task:
        return []
    if "sources" in have:
        same = have["sources"] == sources
    else:
        files = [RunDir(run).find_optional(*rel.split("/", 1)) for rel in sources]
        same = all(f is not None and f.stat().st_mtime < path.stat().st_mtime for f in files)
    return have.get("sweep", []) if same else []


def hand_over_stage1(run: Path, root: Path, task: str, demos_hash: str | None = None) -> Path | None:
    """Write FA-RDP's Stage 1 to ``root/<task>/fardp_stage1/``, unless it is committed already: FA-RDP's own
    folder holds it, or this run's Stage 1 was itself seeded from committed weights."""
    from fardp.pipeline import stage_done

    seeded = (stage_done(run, "stage1") or {}).get("from_weights")
    if read_manifest(folder(root, task, "fardp")) is not None or seeded:
        return None
    dest = export(run, folder(root, task, HANDOVER), HANDOVER_METHOD)
    if demos_hash:  # the demos it was trained on: a run on other demos must not start from it
        (dest / DEMOS_FILE).write_text(json.dumps({"demos_hash": demos_hash}) + "\n")
    return dest


def retire_handover(root: Path, task: str) -> None:
    """FA-RDP's folder now holds the same Stage 1: the Stage 1 folder is superseded."""
    h = folder(root, task, HANDOVER)
    if h.exists() and read_manifest(folder(root, task, "fardp")) is not None:
        shutil.rmtree(h)


def seed_stage1(run: Path, source_root: Path, task: str, demos_hash: str | None = None) -> Path | None:
    """Start FA-RDP's run of ``task`` from committed Stage 1 weights: FA-RDP's folder, else the Stage 1 folder.
    The file is checked against its manifest (and a Stage 1 folder's demos hash against ``demos_hash``), copied to
    ``run/stage1/stage1.pt`` and the stage marked done.
    Returns the folder used, or None when ``run`` has its Stage 1 already or nothing is committed."""
    from fardp.pipeline import mark_done, stage_done
    from fardp.rundir import load, save_atomic, sha256, verify_manifest

    if stage_done(run, "stage1") is not None:
        return None
    for name in ("fardp", HANDOVER):
        src = folder(source_root, task, name)
        if (src / "stage1" / "stage1.pt").exists() and read_manifest(src) is not None:
            manifest = verify_manifest(src)
            theirs = json.loads((src / DEMOS_FILE).read_text())["demos_hash"] if (src / DEMOS_FILE).exists() else None
            if demos_hash and theirs and theirs != demos_hash:
                raise WeightsConflict(f"{src} was trained on demos {theirs[:12]}, this run's are {demos_hash[:12]}: "
                                      "one task, one demo set")
            # a training checkpoint of the same tensors (cast to float32 as every load of the folder does), so
            # that Stages 2-3 and the distilled baselines read it as they read a Stage 1 trained here
            ck = {k: v for k, v in load(src / "stage1" / "stage1.pt").items() if k != "format"}
            dst = save_atomic({**ck, "seeded_from": str(src)}, Path(run) / "stage1" / "stage1.pt")
            mark_done(run, "stage1", {"checkpoint": str(dst), "from_weights": str(src),
                                      "sha256": sha256(dst), "commit": manifest.get("commit")})
            return src
    return None
