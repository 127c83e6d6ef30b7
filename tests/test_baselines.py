"""Every registered method: trains through the pipeline on tiny sim demos with a falling loss, saves a
checkpoint that reloads into its runtime policy, and drives a short closed-loop episode through the
latency-faithful harness and the shared 100 Hz command layer."""
import shutil

import numpy as np
import pytest
import torch

from benchmarks.sim_demos import record_demos
from fardp.config import to_dict
from fardp.eval.evaluate import evaluate, sim_config_for
from fardp.experiment import load_experiment
from fardp.pipeline import JobSpec, StageHooks, run_pipeline
from fardp.policies.registry import FARDP_STAGE1, build_policy, method_names, stage_module
from fardp import rundir
from fardp.policies.weights import load_network
from fardp.training.baseline import NetworkTrainer
from fardp.data.windows import to_torch

TASK = "dual_button_press"
TRAIN_STAGES = ["stage1", "stage2", "stage3"]
# tiny networks, a short episode and few DDIM steps, so that all methods fit in the test budget
# one thread per process: on a shared 2-core machine two threads oversubscribe the cores (50x slower steps)
OVERRIDES = ["stage1.threads=1", "stage2.optim.threads=1", "stage3.optim.threads=1", "stage1.steps=24", "stage1.batch_size=8", "stage1.log_every=4", "stage1.lr=2e-3", "stage2.optim.steps=10",
             "stage3.optim.steps=16", "stage3.optim.batch_size=8", "stage3.optim.log_every=4", "stage3.optim.lr=1e-3",
             "sim.episode_seconds=1.5", "baselines.implicit_rdp.ddim_steps=3", "baselines.dp.ddim_steps=3",
             "baselines.rdp.ddim_steps=3", "baselines.consistency.grid_steps=5"]


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    return record_demos(TASK, tmp_path_factory.mktemp("demos") / "demos.zarr", episodes=4)


@pytest.fixture(scope="module")
def fardp_stage1(demos, tmp_path_factory):
    """FA-RDP's Stage 1, trained once: fardp, hf_alone, hf_distilled and consistency all start from it."""
    root = tmp_path_factory.mktemp("teacher")
    (root / "demos").mkdir()
    (root / "demos" / "demos.zarr").symlink_to(demos)
    losses = []
    run_pipeline(JobSpec(task=TASK, preset="tiny", overrides=OVERRIDES, stages=["stage1"]), root,
                 StageHooks(on_metrics=lambda m: losses.append(m["loss"])))
    return root / "stage1", losses


def falling(losses: list[float]) -> bool:
    """The mean of the last two logged losses is below the mean of the first two."""
    return np.mean(losses[-2:]) < np.mean(losses[:2])


def fixed_batch_loss(model, trainer) -> float:
    """compute_loss on fixed windows with fixed noise: comparable between two sets of weights."""
    rng = np.random.default_rng(7)
    batch = to_torch(trainer.windows.batch(rng.integers(0, len(trainer.windows), 16), trainer.normalizer))
    model.eval()
    with torch.no_grad():
        return float(model.compute_loss(batch, generator=torch.Generator().manual_seed(123))[0])


def test_fardp_stage1_loss_falls(fardp_stage1):
    assert falling(fardp_stage1[1]), np.round(fardp_stage1[1], 4)


@pytest.mark.parametrize("method", method_names())
def test_method_trains_reloads_and_runs_closed_loop(method, demos, fardp_stage1, tmp_path):
    (tmp_path / "demos").mkdir()
    (tmp_path / "demos" / "demos.zarr").symlink_to(demos)
    if stage_module(method, "stage1") == FARDP_STAGE1:
        shutil.copytree(fardp_stage1[0], tmp_path / "stage1")  # a finished stage is not redone
    logged: dict[str, list[float]] = {}
    hooks = StageHooks(on_metrics=lambda m: logged.setdefault(m["stage"], []).append(m["loss"]))
    spec = JobSpec(task=TASK, method=method, preset="tiny", overrides=OVERRIDES, stages=TRAIN_STAGES)
    results = run_pipeline(spec, tmp_path, hooks)
    cfg = load_experiment("tiny", OVERRIDES)

    for stage in TRAIN_STAGES:
        module = stage_module(method, stage)
        if module is None:  # a stage that does not apply is skipped, saying why
            assert results[stage] == {"skipped": True, "reason": f"method {method!r} has no {stage}"}
            continue
        ck = rundir.load(results[stage]["checkpoint"])
        assert ck["config"] == to_dict(cfg)  # the resolved config is stored verbatim
        if ck["method"] == method and method != "fardp":  # a baseline network: its objective on fixed batches fell
            trained, _, _, _ = load_network(results[stage]["checkpoint"], use_ema=False)
            teacher = tmp_path / "stage1" / "stage1.pt" if stage == "stage3" else None
            fresh = NetworkTrainer(cfg, method, demos, tmp_path / "fresh", teacher_ckpt=teacher, show_progress=False,
                                    optim=cfg.stage3.optim if teacher else None)
            before, after = fixed_batch_loss(fresh.model, fresh), fixed_batch_loss(trained, fresh)
            assert after < before, f"{method} {stage}: fixed-batch loss {before:.4f} -> {after:.4f}"
        elif stage in logged and stage != "stage2":
            assert falling(logged[stage]), f"{method} {stage} loss did not fall: {np.round(logged[stage], 4)}"

    # a policy loaded from the run's checkpoints drives one short closed-loop episode (an untrained policy
    # may fail early, e.g. by touching a block: the outcome is the harness's verdict, not asserted here)
    rec = evaluate(lambda: build_policy(method, tmp_path, cfg), TASK, [10_000], sim_config_for(cfg.sim, cfg.model.obs),
                   latency=0.01, method=method, progress=False)[0]
    assert rec.outcome in ("success", "failure") and rec.info["policy_calls"] >= 3 and rec.method == method
    # the shared command layer ran: the commanded pose is traced beside the policy target
    assert {"cmd_x", "target_x", "fx"} <= set(rec.traces)
    assert np.isfinite(rec.traces["cmd_x"].values).all()
    # reloading gives the same actions: a second policy from the same checkpoints on the same observations
    again = evaluate(lambda: build_policy(method, tmp_path, cfg), TASK, [10_000],
                     sim_config_for(cfg.sim, cfg.model.obs), latency=0.01, method=method, progress=False)[0]
    np.testing.assert_allclose(rec.traces["target_x"].values, again.traces["target_x"].values)


def network_calls_per_step(run, monkeypatch, **runtime) -> float:
    """Network calls (denoise, fused or not) per policy call over one short closed-loop episode of hf_alone."""
    from fardp.policies.fardp.model import FARDPModel

    calls = {"n": 0}
    for name in ("denoise", "denoise_extending"):
        original = getattr(FARDPModel, name)

        def counted(self, *a, _original=original, **kw):
            calls["n"] += 1
            return _original(self, *a, **kw)
        monkeypatch.setattr(FARDPModel, name, counted)
    cfg = load_experiment("tiny", OVERRIDES)
    rec = evaluate(lambda: build_policy("hf_alone", run, cfg, **runtime), TASK, [10_000],
                   sim_config_for(cfg.sim, cfg.model.obs), latency=0.01, method="hf_alone", progress=False)[0]
    monkeypatch.undo()
    return calls["n"] / rec.info["policy_calls"]


def test_hf_alone_takes_its_calls_per_step_at_run_time(fardp_stage1, monkeypatch):
    """`runtime.h_steps` / `fardp eval --h-steps` reach HF alone: three calls per step instead of one (mode h
    with a few DDIM steps, one of the box's candidates), and an unset option keeps the config's one."""
    run = fardp_stage1[0].parent
    one = network_calls_per_step(run, monkeypatch)
    three = network_calls_per_step(run, monkeypatch, h_steps=3)
    assert one == pytest.approx(1.0, abs=0.05) and three == pytest.approx(3.0, abs=0.15), (one, three)


def test_eval_refuses_a_call_count_the_latency_profile_did_not_time(fardp_stage1, tmp_path):
    from fardp.cli import main as cli_main

    run = str(fardp_stage1[0].parent)
    base = ["eval", "--policy", run, "--task", TASK, "--trials", "1", "--quiet", "--method", "hf_alone"]
    with pytest.raises(SystemExit, match="latency profile timed the method as configured"):
        cli_main(base + ["--h-steps", "3", "--latency", "profile"])
    with pytest.raises(SystemExit, match="has no run-time option 'h_steps'"):
        cli_main(["eval", "--policy", run, "--task", TASK, "--trials", "1", "--method", "dp", "--h-steps", "3"])
    with pytest.raises(SystemExit, match="at least 1"):
        cli_main(base + ["--h-steps", "0", "--latency", "0.01"])
    # a fixed cost is accepted; the trials are named as the variant and their config records it
    from fardp.records import load_trials

    assert cli_main(base + ["--h-steps", "2", "--latency", "0.01", "--out", str(tmp_path / "ev")]) == 0
    (trial,) = load_trials(tmp_path / "ev")
    assert trial.method == "hf_alone-h2" and trial.config["runtime"]["h_steps"] == 2
