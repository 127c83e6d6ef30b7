"""A campaign's finished work as files to commit: one JSONL per cell, and the float16 weights of every network.

A lab's database and store live on its machines; a campaign longer than one lab's life (trainings spread over
days, labs on other machines) carries what it has finished as committed files, and a later lab imports them
(``fardp-lab import-results DIR --spec campaigns/<name>.yaml``), after which submitting the spec creates only
the jobs for what is still missing (``backend.campaigns.service.advance`` counts the imported trials).

``export`` writes, for every cell whose evaluations have succeeded:

- ``DIR/<task>/<row>/train_seed_<k>/<block>.jsonl``: a header (task, row, method, training seed, block, seeds,
  the eval job's resolved config, the demos' sha256, the commits of the training and of the evaluation, the
  latency model) and one line per trial (``fardp.eval.trial_rows.trial_row``: outcome, failure, lane, modes,
  σ, the charged latency's median, mean, p90, p99), each naming its row and training seed;
- with ``weights``, ``DIR/weights/<task>/<owner row>/train_seed_<k>/``: the training's policy as ``fardp export
  weights`` writes it (EMA weights in float16, config, normaliser, manifest of sha256s; no optimiser state), from
  which ``fardp eval --policy`` replays the cell's trials.
"""
from __future__ import annotations

import json
import shutil
import tempfile
from collections import defaultdict
from pathlib import Path

from sqlalchemy.orm import Session

from backend.artifacts.runfiles import rows as stored_files
from backend.campaigns import carried
from backend.campaigns.models import Campaign
from backend.campaigns.service import best_tau, nodes, spec_of, stage_provenance, stage_result
from backend.jobs.models import Job
from fardp.vocabulary.runtime import CALIBRATION_FILE

WEIGHTS = "weights"


def cell_path(root: Path, task: str, row: str, train_seed: int, block: str) -> Path:
    return Path(root) / task / row / f"train_seed_{train_seed}" / f"{block}.jsonl"


def weights_path(root: Path, task: str, row: str, train_seed: int) -> Path:
    return Path(root) / WEIGHTS / task / row / f"train_seed_{train_seed}"


def _fetch(session: Session, store, job_id: int, dest: Path, prefix: str = "") -> int:
    """The job's stored files under ``prefix`` into ``dest`` (sha256 checked on read); returns how many."""
    n = 0
    for r in stored_files(session, job_id):
        if r.path.startswith(prefix):
            store.fetch(r.key, r.sha256, dest / r.path)
            n += 1
    return n


def _training_source(session: Session, train_job: Job | None) -> dict:
    """Who trained a network: the commit that finished its training and, for a training carried from other labs,
    where each earlier part ran (``training_carried_from``; absent for one trained here from step 0)."""
    out = {"training_commit": stage_provenance(train_job, "stage1").get("commit")}
    earlier = carried.history(session, train_job)
    if earlier:
        out["training_carried_from"] = earlier
    return out


def _provenance(session: Session, spec, eval_job: Job, train_job: Job | None, demos_job: Job | None) -> dict:
    """What a lab cell's header records beyond its trials: the campaign, protocol and preset, the demos' sha256,
    the commits that evaluated and trained it (and where a carried training ran before), and the eval job's
    overrides."""
    return {"protocol": spec.protocol, "campaign": spec.name,
            "demos_hash": stage_provenance(demos_job, "demos").get("demos_sha256"),
            "commit": stage_provenance(eval_job, "eval").get("commit"),
            **_training_source(session, train_job), "preset": spec.preset,
            "overrides": list(eval_job.overrides or [])}


def export(session: Session, camp: Campaign, store, out: Path, weights: bool = False,
           on_file=None, unfinished: bool = False) -> list[Path]:
    """Write every finished cell of the campaign (and, with ``weights``, every finished training's weights;
    with ``unfinished``, every unfinished training's run as it stands: ``backend.campaigns.carried``) under
    ``out``; returns the files and folders written. A cell whose evaluations have not all succeeded, or do not
    cover its block's first seeds without a gap, is left out (it is not a cell yet). A carried run under ``out``
    whose training has since succeeded here is removed (its weights and cells replace it)."""
    from fardp.eval.trial_rows import records_cell, write_cell
    from fardp.records import load_trials

    spec = spec_of(camp)
    have = nodes(session, camp)
    job = {k: session.get(Job, n.job_id) for k, n in have.items() if n.job_id is not None}
    evals: dict[tuple, list[str]] = defaultdict(list)
    for key, node in have.items():
        if node.kind == "eval":
            evals[(node.row, node.task, node.train_seed, node.block)].append(key)
    written: list[Path] = []
    with tempfile.TemporaryDirectory(prefix="fardp-cells-") as tmp:
        for (row, task, seed, block), keys in sorted(evals.items()):
            if not all(job.get(k) is not None and job[k].status == "succeeded" for k in keys):
                continue
            records = []
            for k in sorted(keys):
                folder = Path(tmp) / f"job{job[k].id}"
                _fetch(session, store, job[k].id, folder, "eval/trials/")
                records += load_trials(folder / "eval" / "trials")
            records.sort(key=lambda r: r.seed)
            first = spec.blocks[block].start
            if [r.seed for r in records] != list(range(first, first + len(records))) or not records:
                continue
            eval_job = job[sorted(keys)[0]]
            header, lines = records_cell(records, task, row, spec.rows[row].method, seed, config=eval_job.config,
                                         **_provenance(session, spec, eval_job,
                                                       job.get(f"train/{spec.owner(row)}/{task}/{seed}"),
                                                       job.get(f"demos/{task}")))
            path = write_cell(cell_path(out, task, row, seed, block), header, lines)
            written.append(path)
            if on_file is not None:
                on_file(path)
        if weights:
            written += _export_weights(session, spec, have, job, store, Path(out), Path(tmp), on_file)
    written += _export_unfinished(session, spec, have, job, store, Path(out), on_file, write=unfinished)
    return written


def _network_row(spec, node) -> str:
    """The row whose folder holds a training's network: a distillation's own row, else the training's owner."""
    return node.row if node.kind == "distil" else spec.owner(node.row)


def _calibration(spec, have, job, row: str, task: str, seed: int) -> dict | None:
    """The campaign's τ calibration of a training (the rule's choice and each threshold's result), or None for a
    row without τ or whose calibration has not finished."""
    keys = [k for k in have if k.startswith(f"calibrate/{row}/{task}/{seed}/")]
    if not keys or not all(job.get(k) is not None and job[k].status == "succeeded" for k in keys):
        return None
    results = sorted((have[k].tau, stage_result(job[k], "eval")) for k in keys)
    return {"task": task, "tau": best_tau(results), "taus": [t for t, _ in results],
            "seeds": [spec.calibration.start, spec.calibration.start + spec.calibration.trials - 1],
            "rule": spec.calibration.rule, "campaign": spec.name,
            "rows": [{"tau": t, "success_rate": r.get("success_rate"), "h_share": r.get("h_share")}
                     for t, r in results]}


def _export_weights(session, spec, have, job, store, out: Path, tmp: Path, on_file) -> list[Path]:
    from fardp.policies.weights_export import export_weights

    written = []
    for key, node in sorted(have.items()):
        if node.kind not in ("train", "distil") or job.get(key) is None or job[key].status != "succeeded":
            continue
        row = _network_row(spec, node)
        dest = weights_path(out, node.task, row, node.train_seed)
        run = tmp / f"run{job[key].id}"
        _fetch(session, store, job[key].id, run)
        calibration = _calibration(spec, have, job, row, node.task, node.train_seed)
        if calibration is not None:  # the τ its cells ran with travels with the weights (fardp eval reads it)
            (run / CALIBRATION_FILE).write_text(json.dumps(calibration, indent=1))
        if dest.exists():
            shutil.rmtree(dest)
        export_weights(run, dest, method=spec.rows[row].method, eval_latency=spec.latency,
                       source={"run": f"job {job[key].id} of the campaign {spec.name} ({key})",
                               "train_seed": node.train_seed, **_training_source(session, job[key])})
        shutil.rmtree(run)
        written.append(dest)
        if on_file is not None:
            on_file(dest)
    return written


def _step_of(session: Session, job: Job) -> int | None:
    """The step of the job's newest stored checkpoint (what a carried run goes on from)."""
    from sqlalchemy import select

    from backend.artifacts.models import Checkpoint

    meta = session.scalar(select(Checkpoint.meta).where(Checkpoint.job_id == job.id).order_by(Checkpoint.id.desc())
                          .limit(1))
    return (meta or {}).get("step")


def _export_unfinished(session, spec, have, job, store, out: Path, on_file, write: bool) -> list[Path]:
    """Each unfinished training's run folder as ``carried`` describes it (``write``); a carried folder whose
    training has succeeded here is removed either way."""
    from fardp.provenance import code_commit

    written = []
    for key, node in sorted(have.items()):
        j = job.get(key)
        if node.kind not in carried.KINDS or j is None:
            continue
        row = _network_row(spec, node)
        dest = carried.unfinished_path(out, node.task, row, node.train_seed)
        if j.status == "succeeded":
            if dest.exists():
                shutil.rmtree(dest)
                if on_file is not None:
                    on_file(dest)
            continue
        reused = {st.name for st in j.stages if st.status == "reused"}
        own = [r for r in stored_files(session, j.id)
               if r.path.split("/", 1)[0] not in reused and r.path not in carried.NOT_CARRIED]
        if not write or not any(r.path.endswith(".pt") for r in own):
            continue  # nothing stored past the start: the next lab starts it afresh
        if dest.exists():
            shutil.rmtree(dest)
        for r in own:
            store.fetch(r.key, r.sha256, dest / r.path)
        done = [st.name for st in j.stages if st.status in ("succeeded", "skipped")]
        manifest = {"format": carried.FORMAT, "campaign": spec.name, "node": key, "kind": node.kind, "row": row,
                    "task": node.task, "train_seed": node.train_seed, "config": j.config,
                    "demos_sha256": stage_provenance(job.get(f"demos/{node.task}"), "demos").get("demos_sha256"),
                    "stages_done": done, "stage": next((st.name for st in j.stages if st.status not in
                                                        ("succeeded", "skipped", "reused")), None),
                    "step": _step_of(session, j),
                    "source": {"run": f"job {j.id} of the campaign {spec.name} ({key}), attempt {j.attempt}, "
                                      f"{j.status}", "export_commit": code_commit()},
                    "carried_from": carried.history(session, j),
                    "files": {r.path: r.sha256 for r in own}}
        (dest / carried.MANIFEST).write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
        written.append(dest)
        if on_file is not None:
            on_file(dest)
    return written
