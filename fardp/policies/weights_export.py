"""``fardp export weights``: a trained run -> a weights-only policy folder (what ``benchmarks/checkpoints/`` holds).

The folder keeps the run folder's layout (``DIR/<stage>/<file>``), so every policy factory of the registry loads
it as it loads the run (:func:`fardp.rundir.load` reads the weights format). Each checkpoint the method's policy
loads (:func:`fardp.policies.registry.policy_files`) is rewritten with only what the policy reads: the EMA of the
network's parameters in float16 (buffers, such as noise schedules, stay float32: float16 would round a schedule's
values near 1 to 1), the resolved config, the normaliser statistics and the model kwargs. Optimiser, scheduler,
RNG state, the raw (non-EMA) weights and Stage 3's distillation target are left out. ``manifest.json`` names
the method, task, stages, dtype, each file's sha256, the source checkpoints' sha256 and the code's commit, and
(``eval_latency``) the latency model the folder's committed cells were charged under, which ``fardp eval``
defaults to.

Torch's own format is used (a plain dict, read back with ``torch.load(weights_only=True)``, which unpickles
no code) rather than safetensors: safetensors is not a dependency of the project, and a file of it holds
tensors only, while each file here also carries the config and normaliser the policy needs.
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import torch
import yaml

from fardp.provenance import code_commit
from fardp.rundir import (CONFIG_FILE, MANIFEST_FILE, STAGES, WEIGHTS_FORMAT, RunDir, load, sha256)
from fardp.vocabulary.runtime import CALIBRATION_FILE  # the run's τ, copied into the folder with the weights

DTYPE = torch.float16
EVAL_LATENCY = "eval_latency"  # manifest key: the latency model the folder's committed trials were charged under


class ExportError(ValueError):
    """A run cannot be exported (a stage the method needs is missing, the output folder is not empty)."""


def detect_method(run: RunDir) -> str:
    """The method a run was trained for: the registered method a stage's checkpoint is named after
    (``stage1/dp.pt``), else the method its first checkpoint records (FA-RDP's ``stage1/stage1.pt``)."""
    from fardp.policies.registry import method_names

    for m in method_names():
        if any((run.stage_dir(s) / f"{m}.pt").exists() for s in STAGES):
            return m
    for s in STAGES:
        for p in sorted(run.stage_dir(s).glob("*.pt")):
            return load(p)["method"]
    raise ExportError(f"run {run.root} has no checkpoint: nothing to export")


def _buffer_names(ck: dict) -> set[str]:
    """Names of the network's buffers (kept float32): the network is built from the checkpoint's own kwargs."""
    from fardp.policies.fardp.indicator import IndicatorHead
    from fardp.policies.registry import network_class
    from fardp.policies.weights import network_config

    if "head" in ck:
        net = IndicatorHead(**ck["head_kwargs"])
    else:
        net = network_class(ck["method"]).build(network_config(ck["config"]), teacher=None, **ck["model_kwargs"])
    return {n for n, _ in net.named_buffers()}


def _half(state: dict, keep: set[str]) -> dict:
    return {k: (v.detach().to(DTYPE).clone() if v.is_floating_point() and k not in keep else v.detach().clone())
            for k, v in state.items()}


def weights_only(ck: dict) -> dict:
    """The part of a training checkpoint a policy reads, its float parameters in float16."""
    keep = _buffer_names(ck)
    out = {"format": WEIGHTS_FORMAT, "stage": ck.get("stage"), "method": ck["method"], "config": ck["config"],
           "task": ck.get("task")}
    if "head" in ck:  # Stage 2's indicator head (the policy loads the trained head, there is no EMA of it)
        out.update(head_kwargs=ck["head_kwargs"], head=_half(ck["head"], keep))
    else:
        out.update(model_kwargs=ck["model_kwargs"], normalizer=ck["normalizer"],
                   state={"ema": {"model": _half(ck["state"]["ema"]["model"], keep)}})
    return out


def folder_size(root: str | Path) -> int:
    return sum(p.stat().st_size for p in Path(root).rglob("*") if p.is_file())


def export_weights(run_dir: str | Path, out_dir: str | Path, method: str | None = None,
                   eval_latency: str | float | None = None, source: dict | None = None) -> dict:
    """Write the weights folder of ``method``'s policy of a run to ``out_dir``; returns the manifest (with
    ``bytes``, the folder's size). Raises ExportError for a run that lacks a checkpoint the policy loads.
    ``eval_latency``: the latency model the folder's committed trials were charged under (see
    :func:`record_eval_latency`). ``source``: what to record of where the run came from beyond its folder (a lab
    job, its campaign and training commit), merged into the manifest's ``source``."""
    from fardp.policies.registry import get_spec, policy_files

    run = RunDir(run_dir)
    if not run.root.is_dir():
        raise FileNotFoundError(f"run folder {run.root} does not exist")
    method = method or detect_method(run)
    get_spec(method)  # unknown method: KeyError naming the known ones
    out = Path(out_dir)
    if out.exists() and any(out.iterdir()):
        raise ExportError(f"{out} exists and is not empty")
    sources = {}
    for rel in policy_files(method):
        stage, name = rel.split("/", 1)
        p = run.find_optional(stage, name)
        if p is None:
            raise ExportError(f"run {run.root} has no {rel}: method {method!r} needs "
                              f"{', '.join(policy_files(method))} (train the missing stage first)")
        sources[rel] = p
    out.mkdir(parents=True, exist_ok=True)
    files, task, config = {}, None, None
    for rel, src in sources.items():
        ck = load(src)
        task, config = task or ck.get("task"), config or ck["config"]
        dst = out / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        torch.save(weights_only(ck), dst)
        files[rel] = sha256(dst)
    if run.config_path.exists():  # the run's resolved config, as written; else the one its checkpoints store
        shutil.copyfile(run.config_path, out / CONFIG_FILE)
    else:
        (out / CONFIG_FILE).write_text(yaml.safe_dump(config, sort_keys=False))
    files[CONFIG_FILE] = sha256(out / CONFIG_FILE)
    if (run.root / CALIBRATION_FILE).exists():
        shutil.copyfile(run.root / CALIBRATION_FILE, out / CALIBRATION_FILE)
        files[CALIBRATION_FILE] = sha256(out / CALIBRATION_FILE)
    manifest = {
        "format": WEIGHTS_FORMAT, "method": method, "task": task,
        "stages": sorted({rel.split("/", 1)[0] for rel in sources}),
        "dtype": "float16 (parameters, EMA); buffers float32; cast to float32 at load",
        "files": files,
        "source": {"run": str(run.root.resolve()),
                   "checkpoints": {rel: sha256(src) for rel, src in sources.items()}, **(source or {})},
        "commit": code_commit(),
    }
    if eval_latency is not None:
        manifest[EVAL_LATENCY] = eval_latency
    (out / MANIFEST_FILE).write_text(json.dumps(manifest, indent=1) + "\n")
    return {**manifest, "bytes": folder_size(out)}


def record_eval_latency(folder: str | Path, latency: str | float) -> dict:
    """Write into a weights folder's manifest the latency model its committed trials were charged under
    ("profile" for protocol v2's cells). ``fardp eval --policy DIR`` defaults to it, so that the bare command
    gives back the folder's cell trial for trial; the run's own ``eval.latency`` (the config inside the
    checkpoints, usually "measured") says how the run was set up, not how its cells were evaluated. Only the
    manifest changes (it lists the other files' sha256s and is not listed itself). Returns the manifest.
    The value is stored as given: callers check it with ``fardp.eval.latency.parse_latency`` (policies sit
    below the evaluation layer)."""
    from fardp.rundir import read_manifest

    path = Path(folder) / MANIFEST_FILE
    manifest = read_manifest(folder)
    if manifest is None:
        raise ExportError(f"{folder} has no {MANIFEST_FILE}: not a weights folder")
    manifest[EVAL_LATENCY] = latency
    path.write_text(json.dumps(manifest, indent=1) + "\n")
    return manifest
