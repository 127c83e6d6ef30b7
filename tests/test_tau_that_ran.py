"""Issue 44: a trial records the τ that ran, wherever it was settled (one order: an explicit flag > the run's
``runtime:`` config > its calibration.json > the Stage 2 checkpoint > the default), and its config key follows
it, so the lab never pools a τ = 8 trial with a τ = 3.5 or a τ = 2 one. ``runtime.tau`` out of range is refused
naming the key; ``stage2.tau`` on an eval-only job is refused, not silently ignored."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent / "backend"))  # the lab test helpers

from fardp.cli import main as cli_main  # noqa: E402
from fardp.config import ConfigError  # noqa: E402
from backend.config_key import trial_config_key  # noqa: E402
from fardp.records import load_trials  # noqa: E402
from robot_fakes import write_untrained_run  # noqa: E402

TASK = "dual_button_press"
SHORT = "sim.episode_seconds=1.0"  # the policy is untrained: the run's τ is under test, not its success


@pytest.fixture(scope="module")
def run_tau8(tmp_path_factory):
    """A run made with runtime.tau=8 (its RUN/config.yaml and its checkpoints say so; Stage 2 stored 3.5)."""
    return write_untrained_run(tmp_path_factory.mktemp("tau8") / "run", overrides=["runtime.tau=8", SHORT])


def _eval(run, out, *extra):
    assert cli_main(["eval", "--policy", str(run), "--task", TASK, "--trials", "1", "--latency", "0.01",
                     "--out", str(out), "--quiet", *extra]) == 0
    (trial,) = load_trials(out)
    return trial


def test_fardp_eval_on_a_tau8_run_records_8_and_the_key_of_tau8(run_tau8, tmp_path):
    from fardp.config import to_dict
    from backend.config_key import config_key
    from fardp.experiment import load_experiment
    from fardp.policies.runtime_config import RuntimeConfig, with_runtime

    trial = _eval(run_tau8, tmp_path / "a")
    assert trial.info["tau"] == 8.0 and trial.config["runtime"]["tau"] == 8.0
    # the key of the τ = 8 config as this command runs it (one thread), not of Stage 2's 3.5
    ran = with_runtime(load_experiment("tiny", ["runtime.tau=8", SHORT, "eval.latency=0.01"]),
                       RuntimeConfig(tau=8.0, threads=1))
    assert trial_config_key(trial.config, trial.info) == config_key(to_dict(ran))
    flagged = _eval(run_tau8, tmp_path / "b", "--tau", "2")  # the flag wins over the run's runtime.tau
    assert flagged.info["tau"] == 2.0 and flagged.config["runtime"]["tau"] == 2.0
    assert trial_config_key(flagged.config, flagged.info) != trial_config_key(trial.config, trial.info)


def test_fardp_eval_records_the_latency_model_and_seeds_that_ran(run_tau8, tmp_path):
    """The trial's config says what it ran under: the latency model given (here 10 ms; the run's own config says
    'measured') and the seeds; a weights folder's committed latency model when none is given."""
    trial = _eval(run_tau8, tmp_path / "a", "--seed-start", "30007")
    assert trial.seed == 30007 and trial.config["eval"]["seed_start"] == 30007 and trial.config["eval"]["trials"] == 1
    assert trial.config["eval"]["latency"] == 0.01
    from fardp.policies.weights_export import export_weights

    folder = tmp_path / "weights"
    export_weights(write_untrained_run(tmp_path / "plain", overrides=[SHORT]), folder, method="hf_alone",
                   eval_latency="profile")
    assert cli_main(["eval", "--policy", str(folder), "--method", "hf_alone", "--task", TASK, "--trials", "1",
                     "--out", str(tmp_path / "b"), "--quiet"]) == 0
    (bare,) = load_trials(tmp_path / "b")
    assert bare.config["eval"]["latency"] == "profile"


def test_without_runtime_tau_the_calibration_then_stage2_decide(tmp_path):
    run = write_untrained_run(tmp_path / "run", overrides=[SHORT])
    plain = _eval(run, tmp_path / "a")
    assert plain.info["tau"] == 3.5 and plain.config["runtime"]["tau"] == 3.5  # Stage 2's, recorded as it ran
    (run / "calibration.json").write_text(json.dumps({"tau": 5.0}))
    calibrated = _eval(run, tmp_path / "b")
    assert calibrated.info["tau"] == 5.0 and calibrated.config["runtime"]["tau"] == 5.0
    assert trial_config_key(plain.config, plain.info) != trial_config_key(calibrated.config, calibrated.info)


def test_the_lab_keys_a_trial_by_the_tau_it_ran(run_tau8, tmp_path):
    """Ingest computes the key of what ran: a trial recorded before τ was settled (config runtime.tau = 8, info
    τ = 3.5, as `fardp eval` used to write) keys as a τ = 3.5 trial, not as the τ = 8 one."""
    from lab_helpers import Lab

    from backend.migrate import upgrade
    from fardp.tracking.client import trial_payload

    url = f"sqlite:///{tmp_path / 'lab.sqlite'}"
    upgrade(url)
    lab = Lab(url, tmp_path / "labdata")
    ran8 = _eval(run_tau8, tmp_path / "a")
    old = _eval(run_tau8, tmp_path / "b", "--tau", "3.5")
    old.config["runtime"]["tau"] = 8.0  # the config said 8, the policy ran 3.5
    fresh = _eval(write_untrained_run(tmp_path / "plain", overrides=[SHORT]), tmp_path / "c")
    keys = {}
    for name, trial in (("ran8", ran8), ("old", old), ("fresh", fresh)):
        r = lab.post("/trials", trial_payload(trial))
        assert r.status_code == 201, r.text
        stored = r.json()["trial"]
        keys[name] = (stored["config_key"], stored["tau"])
    assert keys["ran8"][1] == 8.0 and keys["old"][1] == 3.5
    assert keys["old"] == keys["fresh"] != keys["ran8"]


def test_fardp_deploy_takes_tau_and_records_it(run_tau8, tmp_path):
    def deploy(out, *extra):
        assert cli_main(["deploy", "--policy", str(run_tau8), "--robot", "sim", "--task", TASK, "--trials", "1",
                         "--seconds", "1.0", "--yes", "--out", str(out), *extra]) == 0
        (trial,) = load_trials(out / "trials" / "pending")
        return trial

    assert deploy(tmp_path / "a").info["tau"] == 8.0  # the run's runtime.tau
    flagged = deploy(tmp_path / "b", "--tau", "2")
    assert flagged.info["tau"] == 2.0 and flagged.config["runtime"]["tau"] == 2.0
    with pytest.raises(SystemExit, match="--tau"):
        deploy(tmp_path / "c", "--tau", "-5")


def test_runtime_tau_out_of_range_is_refused_naming_the_key(run_tau8, tmp_path, capsys):
    from fardp.experiment import load_experiment

    for bad in ("-5", "0", ".inf"):
        with pytest.raises(ConfigError, match="runtime.tau"):
            load_experiment("tiny", [f"runtime.tau={bad}"])
    with pytest.raises(SystemExit, match="--tau"):
        cli_main(["eval", "--policy", str(run_tau8), "--task", TASK, "--trials", "1", "--tau", "-5", "--quiet"])
    assert cli_main(["pipeline", "--task", TASK, "--out", str(tmp_path / "never"), "--stages", "eval",
                     "runtime.tau=-5"]) == 2
    assert "runtime.tau must be a finite number > 0" in capsys.readouterr().err


def test_the_lab_refuses_runtime_tau_out_of_range_and_stage2_tau_on_an_eval_only_job(tmp_path):
    from lab_helpers import Lab

    from backend.migrate import upgrade

    url = f"sqlite:///{tmp_path / 'lab.sqlite'}"
    upgrade(url)
    lab = Lab(url, tmp_path / "labdata")
    r = lab.post("/jobs", {"task": TASK, "overrides": ["runtime.tau=-5"]})
    assert r.status_code == 422 and "runtime.tau" in r.json()["detail"], r.text
    assert [e["key"] for e in r.json()["errors"]] == ["runtime.tau"]
    r = lab.post("/jobs", {"task": TASK, "stages": ["eval"], "overrides": ["stage2.tau=8"]})
    assert r.status_code == 422 and "stage2.tau" in r.json()["detail"] and "runtime.tau" in r.json()["detail"]
    assert [e["key"] for e in r.json()["errors"]] == ["stage2.tau"]
    with pytest.raises(SystemExit, match="stage2.tau"):  # the command refuses it alike
        cli_main(["pipeline", "--task", TASK, "--out", str(tmp_path / "never"), "--stages", "eval", "stage2.tau=8"])
    # runtime.tau passes (this job is refused only for want of a from_job run to evaluate)
    r = lab.post("/jobs", {"task": TASK, "stages": ["eval"], "overrides": ["runtime.tau=8"]})
    assert r.json()["field"] == "stages" and "tau" not in r.json()["detail"]
    assert lab.post("/jobs", {"task": TASK, "overrides": ["stage2.tau=8"]}).status_code == 201  # Stage 2 runs


def test_fardp_eval_writes_the_cell_a_campaign_imports(run_tau8, tmp_path):
    """--cell: the trials as one committed cell whose header holds the config that ran (τ, latency, seeds) and
    whose lines the lab's import reads, naming the row and training seed."""
    from backend.experiments.campaign import cell_of
    from fardp.eval.trial_rows import check_row, read_cell_lines

    cell = tmp_path / "c" / TASK / "fardp" / "train_seed_0" / "final.jsonl"
    _eval(run_tau8, tmp_path / "a", "--seed-start", "30000", "--cell", str(cell))
    header, lines = read_cell_lines(cell)
    (trial,) = load_trials(tmp_path / "a")
    assert header["config"] == trial.config and header["config"]["runtime"]["tau"] == 8.0
    assert (header["block"], header["seeds"], header["train_seed"], header["latency"]) == ("final", [30000, 30000], 0,
                                                                                          0.01)
    assert cell_of("ignored/path", header) == (TASK, "fardp") and header["tau"] == 8.0
    assert [check_row(line, cell, n)["seed"] for n, line in lines] == [30000]
    assert lines[0][1]["row"] == "fardp" and lines[0][1]["train_seed"] == 0
