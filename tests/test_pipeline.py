"""The staged pipeline on a real sim task with the tiny preset: every stage runs, finished stages are not
redone, trials carry the traces the lab ingests, and the eval/calibrate commands work on the run."""
import json

import pytest

from fardp.cli import main as cli_main
from fardp.records import load_trials
from fardp.pipeline import STAGE_ORDER, JobSpec, StageHooks, run_pipeline, stage_done


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("pipe")
    progress = []
    results = run_pipeline(JobSpec(task="dual_button_press", preset="tiny"), out,
                           StageHooks(on_progress=lambda f, m: progress.append((f, m))))
    return out, results, progress


def test_tiny_pipeline_runs_every_stage(tiny_run):
    out, results, progress = tiny_run
    assert set(results) == set(STAGE_ORDER)
    for stage in STAGE_ORDER:
        assert stage_done(out, stage) is not None
    trials = load_trials(out / "eval" / "trials")
    assert len(trials) == 2
    for tr in trials:
        assert {"sigma", "mode", "latency_s", "contact"} <= set(tr.traces)
        assert tr.config["model"]["d_model"] == 32  # the resolved config travels with the trial
        assert set(tr.traces["mode"].values) <= {0.0, 1.0}
        assert tr.info["tau"] == tr.config["stage2"]["tau"]  # the threshold it ran with, for the trial page
    assert progress and progress[-1][0] == pytest.approx(1.0)


def test_finished_stages_are_not_redone(tiny_run):
    out, _, _ = tiny_run
    before = (out / "stage1" / "stage1.pt").stat().st_mtime_ns
    logs = []
    run_pipeline(JobSpec(task="dual_button_press", preset="tiny", stages=["stage1", "stage2"]), out,
                 StageHooks(on_log=logs.append))
    assert (out / "stage1" / "stage1.pt").stat().st_mtime_ns == before
    assert any("already done" in m for m in logs)


def test_eval_command_prints_wilson_summary(tiny_run, tmp_path, capsys):
    out, _, _ = tiny_run
    rc = cli_main(["eval", "--policy", str(out), "--task", "dual_button_press", "--trials", "1", "--latency", "0.01",
                   "--out", str(tmp_path), "--quiet"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "Wilson 95%" in text and "pre-contact lanes" in text
    assert json.loads((tmp_path / "summary.json").read_text())["n"] == 1
    assert len(load_trials(tmp_path)) == 1  # the summary beside the trials is not read as a trial


def test_calibrate_command_stores_the_best_tau_and_the_policy_uses_it(tiny_run, tmp_path, capsys):
    import shutil

    from fardp.policies.fardp.runtime import FARDPPolicy

    out, _, _ = tiny_run
    run = tmp_path / "run"
    shutil.copytree(out, run)  # the shared run keeps stage 2's tau for the other tests
    rc = cli_main(["calibrate", "--policy", str(run), "--task", "dual_button_press", "--taus", "2,1000",
                   "--trials", "1", "--latency", "0.01", "--write", "--quiet"])
    assert rc == 0
    stored = json.loads((run / "calibration.json").read_text())
    assert [r["tau"] for r in stored["sweep"]] == [2.0, 1000.0] and stored["tau"] in (2.0, 1000.0)
    assert f"wrote tau = {stored['tau']}" in capsys.readouterr().out
    assert FARDPPolicy.from_run(run).tau == stored["tau"]  # the calibration wins over stage 2's config
    assert FARDPPolicy.from_run(out).tau == 3.5
    with pytest.raises(SystemExit, match="--taus"):
        cli_main(["calibrate", "--policy", str(run), "--task", "dual_button_press", "--taus", "low,high"])


def test_unknown_task_is_rejected(capsys):
    with pytest.raises(SystemExit, match="unknown task"):
        cli_main(["pipeline", "--task", "dual_cup_stack", "--out", "/tmp/never"])


def test_a_tau_override_on_an_eval_only_run_reaches_the_trials(tiny_run, tmp_path):
    """runtime.tau on an eval-only job is resolved once (RUN/config.yaml), handed to build_policy and recorded
    on every trial, although Stage 2 stored its own tau (3.5) in stage2.pt (issue 24)."""
    import shutil

    import yaml

    from fardp.pipeline import run_stage

    out, _, _ = tiny_run
    run = tmp_path / "run"
    shutil.copytree(out, run)
    shutil.rmtree(run / "eval")  # the eval stage is done in the shared run; this one evaluates again
    spec = JobSpec(task="dual_button_press", preset="tiny", stages=["eval"], overrides=["runtime.tau=8"])
    result = run_stage("eval", spec, run)
    assert yaml.safe_load((run / "config.yaml").read_text())["runtime"]["tau"] == 8.0  # what this job ran with
    trials = load_trials(run / "eval" / "trials")
    assert trials and {t.info["tau"] for t in trials} == {8.0} and result["tau"] == 8.0
    assert {t.config["runtime"]["tau"] for t in trials} == {8.0}
    # a run-time option the method does not declare is refused, naming it
    with pytest.raises(ValueError, match="no run-time option 'tau'"):
        from fardp.policies.registry import build_policy

        build_policy("dp", run, None, tau=8.0)


def test_a_physics_shift_on_an_eval_job_is_resolved_into_the_run_config_and_recorded_by_every_trial(tiny_run, tmp_path):
    """eval.physics_shift=0.3: RUN/config.yaml says it, every trial drew its hidden parameters above their training
    range and records the shift (info, config, trial row); `fardp eval --physics-shift` records it the same way."""
    import shutil

    import yaml

    from fardp.eval.trial_rows import trial_row
    from fardp.pipeline import run_stage
    from fardp.sim.tasks import get_task

    out, _, _ = tiny_run
    run = tmp_path / "run"
    shutil.copytree(out, run)
    shutil.rmtree(run / "eval")
    spec = JobSpec(task="dual_button_press", preset="tiny", stages=["eval"],
                   overrides=["eval.physics_shift=0.3", "eval.trials=2"])
    run_stage("eval", spec, run)
    assert yaml.safe_load((run / "config.yaml").read_text())["eval"]["physics_shift"] == 0.3
    ranges = get_task("dual_button_press").param_ranges
    trials = load_trials(run / "eval" / "trials")
    assert len(trials) == 2
    for t in trials:
        assert t.info["physics_shift"] == 0.3 and t.config["eval"]["physics_shift"] == 0.3
        assert trial_row(t)["physics_shift"] == 0.3
        assert all(hi <= t.info["params"][k] <= hi + 0.3 * (hi - lo) for k, (lo, hi) in ranges.items())
    rc = cli_main(["eval", "--policy", str(run), "--task", "dual_button_press", "--trials", "1", "--latency", "0.01",
                   "--physics-shift", "0.2", "--out", str(tmp_path / "cli"), "--quiet"])
    assert rc == 0
    (t,) = load_trials(tmp_path / "cli")
    assert t.info["physics_shift"] == 0.2 and t.config["eval"]["physics_shift"] == 0.2


def test_an_eval_job_under_the_latency_profile_refuses_a_changed_call_count(tiny_run, tmp_path):
    """runtime.h_steps=3 with eval.latency=profile would charge three calls as one (the profile timed the
    method as configured): the eval stage refuses before any trial."""
    import shutil

    from fardp.pipeline import run_stage

    out, _, _ = tiny_run
    run = tmp_path / "run"
    shutil.copytree(out, run)
    shutil.rmtree(run / "eval")
    spec = JobSpec(task="dual_button_press", preset="tiny", stages=["eval"],
                   overrides=["runtime.h_steps=3", "eval.latency=profile", "eval.latency_s=null", "eval.trials=1"])
    with pytest.raises(ValueError, match="h_steps changes what a call costs"):
        run_stage("eval", spec, run)
    assert not any((run / "eval").glob("trials/*"))  # no trial was charged the wrong cost
