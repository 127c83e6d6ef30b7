"""`fardp export weights`: a trained run -> a weights-only policy folder (float16 EMA, manifest) that
`fardp eval --policy DIR` and the registry's build_policy load as a run. Tiny FA-RDP (all three stages) and
ImplicitRDP runs on a real sim task; evaluation under the latency profile from the final seed block."""
import json
import shutil

import numpy as np
import pytest
import torch

from benchmarks.sim_demos import record_demos
from fardp.cli import main as cli_main
from fardp.records import load_trials
from fardp.experiment import load_run_config
from fardp.pipeline import JobSpec, StageHooks, run_pipeline
from fardp.policies.registry import build_policy
from fardp.policies.weights_export import ExportError, export_weights
from fardp.rundir import ManifestError, RunDir
from fardp.seeds import FINAL

TASK = "dual_button_press"
# the tiny preset cut further (as tests/test_baselines.py does), one thread: a shared 2-core machine
OVERRIDES = ["stage1.threads=1", "stage2.optim.threads=1", "stage3.optim.threads=1", "stage1.steps=24",
             "stage1.batch_size=8", "stage1.log_every=4", "stage1.lr=2e-3", "stage2.optim.steps=10",
             "stage3.optim.steps=16", "stage3.optim.batch_size=8", "stage3.optim.log_every=4", "stage3.optim.lr=1e-3",
             "sim.episode_seconds=1.5", "baselines.implicit_rdp.ddim_steps=3"]
TRAIN = ["stage1", "stage2", "stage3"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    demos = record_demos(TASK, tmp_path_factory.mktemp("demos") / "demos.zarr", episodes=4)
    out = {}
    for method in ("fardp", "implicit_rdp"):
        root = tmp_path_factory.mktemp(method)
        (root / "demos").mkdir()
        (root / "demos" / "demos.zarr").symlink_to(demos)
        run_pipeline(JobSpec(task=TASK, method=method, preset="tiny", overrides=OVERRIDES, stages=TRAIN), root,
                     StageHooks())
        exported = tmp_path_factory.mktemp(f"{method}-weights") / "w"
        assert cli_main(["export", "weights", str(root), "--out", str(exported), "--method", method]) == 0
        out[method] = (root, exported)
    return out


def _eval(policy, out, seeds, method=None):
    argv = ["eval", "--policy", str(policy), "--task", TASK, "--seeds", ",".join(map(str, seeds)),
            "--latency", "profile", "--out", str(out), "--quiet"] + (["--method", method] if method else [])
    assert cli_main(argv) == 0
    return sorted(load_trials(out), key=lambda t: t.seed)


# the wall clock each call took is recorded beside the profile's draw (which is what the sim time ran with)
WALL_CLOCK = {"measured_latency_s", "inference_s"}


def _same_trials(a, b):
    for x, y in zip(a, b, strict=True):
        assert (x.seed, x.outcome, x.failure_category, x.lane) == (y.seed, y.outcome, y.failure_category, y.lane)
        assert set(x.traces) == set(y.traces)
        assert "latency_s" in x.traces
        for k in set(x.traces) - WALL_CLOCK:
            np.testing.assert_array_equal(x.traces[k].t, y.traces[k].t, err_msg=k)
            np.testing.assert_array_equal(x.traces[k].values, y.traces[k].values, err_msg=k)


@pytest.mark.parametrize("method", ["fardp", "implicit_rdp"])
def test_evaluating_the_folder_twice_under_the_latency_profile_gives_identical_trials(runs, method, tmp_path):
    _, exported = runs[method]
    seeds = [FINAL.start, FINAL.start + 1]
    a = _eval(exported, tmp_path / "a", seeds)  # the method comes from the folder's manifest
    b = _eval(exported, tmp_path / "b", seeds)
    assert [t.method for t in a] == [method] * 2
    _same_trials(a, b)


def _actions(policy, obs_list):
    policy.reset(seed=FINAL.start)
    return np.stack([policy.act(o).target for o in obs_list])


@pytest.mark.parametrize("method", ["fardp", "implicit_rdp"])
def test_the_folder_acts_as_the_full_precision_run_within_float16_rounding(runs, method, tmp_path):
    root, exported = runs[method]
    full = build_policy(method, root, load_run_config(root), seed=0)
    half = build_policy(method, exported, load_run_config(exported), seed=0)
    # the network arithmetic stays float32: the folder's float16 weights are cast back at load
    assert all(p.dtype == torch.float32 for p in half.teacher.parameters())
    diff = max(float((a.float() - b.float()).abs().max())
               for a, b in zip(full.teacher.state_dict().values(), half.teacher.state_dict().values()))
    assert 0 < diff < 1e-2  # rounded, not copied, not broken
    seeds = [FINAL.start, FINAL.start + 1, FINAL.start + 2]
    ref = _eval(root, tmp_path / "full", seeds, method=method)
    got = _eval(exported, tmp_path / "half", seeds)
    assert [t.outcome for t in got] == [t.outcome for t in ref]
    # the commanded targets of the same trials, step for step: float16 weights move them by rounding only
    # (measured on the tiny runs: about 4e-5 m for both methods; see docs/benchmarks.md "Committed policies")
    worst = 0.0
    for x, y in zip(ref, got):
        for k in ("target_x", "target_y", "target_z"):
            a, b = x.traces[k].values, y.traces[k].values
            assert len(a) == len(b), k
            worst = max(worst, float(np.abs(a - b).max()))
    print(f"{method}: max commanded-target difference, float16 folder vs float32 run: {worst:.2e} m")
    assert worst < 1e-3


class SideBySide:
    """Drives the trial with the full-precision policy and asks the folder's policy the same observation at
    every call (both reset with the trial's seed), recording how far its target is from the run's."""

    def __init__(self, full, half):
        self.full, self.half, self.diffs = full, half, []

    def reset(self, seed=None):
        self.full.reset(seed=seed)
        self.half.reset(seed=seed)

    def act(self, obs):
        a, b = self.full.act(obs), self.half.act(obs)
        self.diffs.append(float(np.abs(np.asarray(a.target) - np.asarray(b.target)).max()))
        return a


@pytest.mark.parametrize("method", ["fardp", "implicit_rdp"])
def test_on_the_same_observations_the_folder_acts_as_the_run_within_float16_rounding(runs, method):
    from fardp.eval.evaluate import evaluate, sim_config_for

    root, exported = runs[method]
    cfg = load_run_config(root)
    pair = SideBySide(build_policy(method, root, cfg), build_policy(method, exported, load_run_config(exported)))
    evaluate(lambda: pair, TASK, [FINAL.start], sim_config_for(cfg.sim, cfg.model.obs), 0.01, method=method,
             progress=False)
    print(f"{method}: {len(pair.diffs)} calls, max target difference on the same observation {max(pair.diffs):.2e}")
    assert len(pair.diffs) > 5 and 0 < max(pair.diffs) < 1e-3


def test_the_folder_holds_no_optimizer_state_and_is_much_smaller(runs):
    root, exported = runs["fardp"]
    m = json.loads((exported / "manifest.json").read_text())
    assert m["method"] == "fardp" and m["stages"] == TRAIN and m["task"] == TASK
    assert set(m["files"]) == {"stage1/stage1.pt", "stage2/stage2.pt", "stage3/stage3.pt", "config.yaml"}
    run_bytes = sum((root / rel).stat().st_size for rel in m["source"]["checkpoints"])
    folder_bytes = sum(p.stat().st_size for p in exported.rglob("*") if p.is_file())
    assert folder_bytes < run_bytes / 4, (folder_bytes, run_bytes)
    for rel in m["files"]:
        if rel.endswith(".pt"):
            ck = torch.load(exported / rel, weights_only=True)
            assert not {"optimizer", "scheduler", "rng", "target"} & (set(ck) | set(ck.get("state", {})))
            weights = ck["head"] if "head" in ck else ck["state"]["ema"]["model"]
            assert torch.float16 in {v.dtype for v in weights.values()}
    assert (exported / "config.yaml").read_bytes() == (root / "config.yaml").read_bytes()


def test_a_folder_is_charged_by_default_as_its_committed_cells_were(runs, tmp_path, capsys):
    """`fardp export weights --eval-latency` writes the cells' latency model into the manifest, and `fardp eval
    --policy DIR` without --latency charges it (the run's own eval.latency is 'measured', the wall clock)."""
    root, _ = runs["fardp"]
    folder = tmp_path / "w"
    assert cli_main(["export", "weights", str(root), "--out", str(folder), "--eval-latency", "0.0125"]) == 0
    assert json.loads((folder / "manifest.json").read_text())["eval_latency"] == "0.0125"
    capsys.readouterr()
    assert cli_main(["eval", "--policy", str(folder), "--task", TASK, "--seeds", str(FINAL.start),
                     "--out", str(tmp_path / "e"), "--quiet"]) == 0
    assert "latency model: fixed 12.5 ms" in capsys.readouterr().out
    (trial,) = load_trials(tmp_path / "e")
    assert np.all(trial.traces["latency_s"].values == 0.0125)
    # and τ's sweep on the folder is charged the same way
    from fardp.commands.calibrate import _folder_latency
    assert _folder_latency(folder) == 0.0125 and _folder_latency(root) is None  # a run: measured, as before
    # --latency still wins over the folder's
    assert cli_main(["eval", "--policy", str(folder), "--task", TASK, "--seeds", str(FINAL.start),
                     "--latency", "0.02", "--out", str(tmp_path / "f"), "--quiet"]) == 0
    (trial,) = load_trials(tmp_path / "f")
    assert np.all(trial.traces["latency_s"].values == 0.02)
    # a value that is no latency model is refused before anything is written
    with pytest.raises(SystemExit, match="--eval-latency"):
        cli_main(["export", "weights", str(root), "--out", str(tmp_path / "x"), "--eval-latency", "fast"])
    assert not (tmp_path / "x").exists()


def test_a_tampered_file_is_refused_naming_it(runs, tmp_path, capsys):
    _, exported = runs["fardp"]
    bad = tmp_path / "bad"
    shutil.copytree(exported, bad)
    p = bad / "stage2" / "stage2.pt"
    p.write_bytes(p.read_bytes()[:-1] + bytes([p.read_bytes()[-1] ^ 1]))
    with pytest.raises(ManifestError, match="stage2.pt"):
        build_policy("fardp", bad, None)
    with pytest.raises(SystemExit, match="stage2.pt does not match"):
        cli_main(["eval", "--policy", str(bad), "--task", TASK, "--trials", "1", "--latency", "0.01",
                  "--out", str(tmp_path / "e"), "--quiet"])
    (bad / "stage2" / "extra.pt").write_bytes(b"x")  # a file slipped in is refused too
    shutil.copyfile(exported / "stage2" / "stage2.pt", p)
    with pytest.raises(ManifestError, match="extra.pt is not listed"):
        RunDir(bad).stored_config()


def test_a_run_lacking_a_stage_the_method_needs_is_refused(runs, tmp_path, capsys):
    root, _ = runs["fardp"]
    partial = tmp_path / "partial"
    shutil.copytree(root / "stage1", partial / "stage1")
    with pytest.raises(ExportError, match="no stage2/stage2.pt"):
        export_weights(partial, tmp_path / "w", method="fardp")
    with pytest.raises(SystemExit, match="needs stage1/stage1.pt, stage2/stage2.pt, stage3/stage3.pt"):
        cli_main(["export", "weights", str(partial), "--out", str(tmp_path / "w2")])
    m = export_weights(partial, tmp_path / "w3", method="hf_alone")  # Stage 1 alone is hf_alone's policy
    assert m["stages"] == ["stage1"]


def test_fardps_folder_serves_the_rows_evaluated_from_its_run_and_no_other(runs, tmp_path):
    """HF alone and HF-distilled alone are evaluated from FA-RDP's run (as the tables do): `fardp eval --method
    hf_alone` on FA-RDP's exported folder runs, in mode h; a method with its own run is refused, naming both."""
    _, folder = runs["fardp"]
    (trial,) = _eval(folder, tmp_path / "ev", [10_000], method="hf_alone")
    assert trial.method == "hf_alone" and set(trial.traces["mode"].values) == {1.0}  # mode h only
    with pytest.raises(SystemExit, match="holds a 'fardp' policy, not 'implicit_rdp'"):
        _eval(folder, tmp_path / "ev2", [10_000], method="implicit_rdp")


@pytest.mark.parametrize("method", sorted(__import__("fardp.policies.registry", fromlist=["x"]).METHODS))
def test_every_method_names_the_checkpoints_its_policy_loads(method, tmp_path):
    """Each registered method is exportable: the registry names its policy's files, and a run without them is
    refused naming each (no training: an empty run folder)."""
    from fardp.policies.registry import policy_files

    files = policy_files(method)
    assert files and all(f.split("/")[0] in ("stage1", "stage2", "stage3") for f in files)
    (tmp_path / "run").mkdir()
    with pytest.raises(ExportError, match=f"needs {', '.join(files)}"):
        export_weights(tmp_path / "run", tmp_path / "w", method=method)
    assert not (tmp_path / "w").exists()  # nothing half-written


def test_the_committed_policies_fit_the_budget_and_match_their_manifests():
    """benchmarks/checkpoints/ (the re-test's final policies, issue 21): at most 25 MB, every folder intact."""
    from pathlib import Path

    from fardp.rundir import verify_manifest

    bench = Path(__file__).resolve().parents[1] / "benchmarks"
    manifests = []
    for root in (bench / "checkpoints",):
        assert sum(p.stat().st_size for p in root.rglob("*") if p.is_file()) <= 25 * 2**20
        manifests += root.glob("*/*/manifest.json")
    assert manifests
    for manifest in manifests:
        m = verify_manifest(manifest.parent)
        assert (m["task"], m["method"]) == (manifest.parent.parent.name, manifest.parent.name)  # <task>/<method>/


def test_a_training_run_beside_another_tools_manifest_still_loads(runs, tmp_path):
    root, _ = runs["implicit_rdp"]
    run = tmp_path / "run"
    shutil.copytree(root, run, symlinks=True)
    (run / "manifest.json").write_text(json.dumps({"name": "not ours"}))  # e.g. a data tool's manifest
    build_policy("implicit_rdp", run, load_run_config(run))


@pytest.mark.parametrize("method", ["fardp", "implicit_rdp"])
def test_an_eval_stage_under_eval_weights_float16_acts_as_the_exported_folder(runs, method, tmp_path):
    """eval.weights=float16 (a campaign's float16_rows): the eval stage of a run exports its policy files to
    RUN/float16 and acts with them, so a lab job gives the trials `fardp eval --policy FOLDER` gives, trace for
    trace (under one latency model: the tiny preset charges 10 ms a call); float32, the run's own weights, does
    not. A bad value is refused naming the key."""
    from fardp.eval.config import EvalConfig

    root, exported = runs[method]
    seeds = [FINAL.start, FINAL.start + 1]
    cli = ["eval", "--task", TASK, "--seeds", ",".join(map(str, seeds)), "--latency", "0.01", "--quiet"]
    assert cli_main(cli + ["--policy", str(exported), "--out", str(tmp_path / "folder")]) == 0
    folder = sorted(load_trials(tmp_path / "folder"), key=lambda t: t.seed)
    stage = {}
    for weights in ("float16", "float32"):
        run = tmp_path / weights
        shutil.copytree(root, run, symlinks=True)
        over = OVERRIDES + [f"eval.weights={weights}", f"eval.seed_start={seeds[0]}", "eval.trials=2"]
        run_pipeline(JobSpec(task=TASK, method=method, preset="tiny", overrides=over, stages=["eval"]), run,
                     StageHooks())
        stage[weights] = sorted(load_trials(run / "eval" / "trials"), key=lambda t: t.seed)
    assert (tmp_path / "float16" / "float16" / "manifest.json").exists()
    assert not (tmp_path / "float32" / "float16").exists()
    _same_trials(stage["float16"], folder)
    assert stage["float16"][0].config["eval"]["weights"] == "float16"  # what ran is what the trial records
    with pytest.raises(AssertionError):  # the float16 rounding is visible in the actions
        _same_trials(stage["float32"], folder)
    with pytest.raises(ValueError, match="eval.weights must be one of float32, float16"):
        EvalConfig(weights="bfloat16")
