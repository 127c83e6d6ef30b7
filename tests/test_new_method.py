"""A new method is one folder (issues 24, 44): a package written to a plugin folder outside the repository,
named by ``FARDP_METHOD_PATH``, with its spec (``method.py``), its config section, its network and its
policy. With no edit anywhere else it registers itself, its section joins every experiment config
(``baselines.hold_mean``), it trains and evaluates through the same doors as the shipped methods (the
pipeline's stages, the shared trainer, ``build_policy``), and the lab's API shows it in the results tables
under its own label."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

PACKAGE = {
    "__init__.py": "",
    "method.py": '''
        """The method's entry in the registry: the one thing that makes this folder a method."""
        from fardp.policies.registry import BASELINE_STAGE, MethodSpec

        SPEC = MethodSpec(
            config="hold_mean.config:HoldMeanConfig", model="hold_mean.model:MeanActionModel",
            policy="hold_mean.policy:policy_from_run", stages={"stage1": BASELINE_STAGE},
            label="Hold-the-mean policy", short_label="Hold", summary="test method: hold the pose")
        ''',
    "config.py": '''
        from dataclasses import dataclass


        @dataclass
        class HoldMeanConfig:
            hold_s: float = 0.1  # how long each step holds the pose
        ''',
    "model.py": '''
        """A constant action chunk: the smallest network the shared trainer can fit (a learned mean action)."""
        import torch
        import torch.nn as nn

        from fardp.interfaces import ACTION_L


        class MeanActionModel(nn.Module):
            @classmethod
            def build(cls, cfg, lowdim_dim, n_cameras, teacher=None):
                return cls(cfg.model.action_dim, lowdim_dim, n_cameras)

            def __init__(self, action_dim, lowdim_dim=0, n_cameras=0):
                super().__init__()
                self.lowdim_dim, self.n_cameras = lowdim_dim, n_cameras
                self.mean = nn.Parameter(torch.zeros(action_dim))

            def optimizer_groups(self, weight_decay):  # the shared trainer's AdamW parameter groups
                return [{"params": list(self.parameters()), "weight_decay": 0.0}]

            def compute_loss(self, batch, generator=None):
                loss = ((batch[ACTION_L] - self.mean) ** 2).mean()
                return loss, {"loss": loss.item()}
        ''',
    "policy.py": '''
        """Holds the TCP where it is and reports the learned mean, so a test can tell the trained weights loaded."""
        from fardp.interfaces import PolicyStep
        from fardp.policies.weights import load_network
        from fardp.rundir import RunDir, method_checkpoint_name


        class HoldPolicy:
            def __init__(self, model, hold_s):
                self.model, self.hold_s = model, hold_s

            def reset(self, seed=None):
                pass

            def act(self, obs):
                return PolicyStep(target=obs["tcp_pose"].copy(), hold=self.hold_s,
                                  info={"mean_norm": float(self.model.mean.norm())})


        def policy_from_run(run_dir, cfg=None, seed=0):
            model, _, stored, _ = load_network(RunDir(run_dir).find("stage1", method_checkpoint_name("hold_mean")))
            return HoldPolicy(model, (cfg or stored).baselines.hold_mean.hold_s)
        ''',
}


@pytest.fixture
def hold_mean(tmp_path, monkeypatch):
    from fardp.policies import registry

    plugins = tmp_path / "plugins"
    pkg = plugins / "hold_mean"  # the one folder
    pkg.mkdir(parents=True)
    for name, text in PACKAGE.items():
        (pkg / name).write_text(textwrap.dedent(text))
    monkeypatch.setenv(registry.PATH_ENV, str(plugins))
    path_before = list(sys.path)
    registry.discover()
    yield plugins
    registry.METHODS.pop("hold_mean", None)
    sys.path[:] = path_before
    for mod in [m for m in sys.modules if m == "hold_mean" or m.startswith("hold_mean.")]:
        del sys.modules[mod]


def test_a_method_in_a_folder_of_its_own_registers_itself_in_any_process(hold_mean):
    from fardp.experiment import load_experiment
    from fardp.policies.registry import PATH_ENV, method_names

    assert "hold_mean" in method_names()
    cfg = load_experiment("tiny", ["baselines.hold_mean.hold_s=0.25"])  # its config section, from its folder
    assert cfg.baselines.hold_mean.hold_s == 0.25 and cfg.baselines.dp.ddim_steps > 0
    # another process (the lab's worker, the CLI) finds it through the same variable
    code = "from fardp.policies.registry import method_names; print(' '.join(method_names()))"
    env = {**os.environ, PATH_ENV: str(hold_mean), "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert "hold_mean" in out.stdout.split(), out.stderr


def test_it_trains_evaluates_and_shows_in_the_lab_tables(hold_mean, tmp_path, monkeypatch):
    from fardp.experiment import load_run_config
    from fardp.pipeline import JobSpec, run_pipeline
    from fardp.policies.registry import build_policy
    from fardp.records import load_trials

    run = tmp_path / "run"
    spec = JobSpec(task="dual_button_press", method="hold_mean", preset="tiny", seed=0,
                   overrides=["stage1.steps=30", "baselines.hold_mean.hold_s=0.2"])
    results = run_pipeline(spec, run)
    assert results["stage2"]["skipped"] and results["stage3"]["skipped"]  # stages it does not declare
    assert (run / "stage1" / "hold_mean.pt").exists() and results["stage1"]["final"]["step"] == 30
    trials = load_trials(run / "eval" / "trials")
    assert len(trials) == 2 and {t.method for t in trials} == {"hold_mean"}
    # the policy loaded the trained weights (the mean moved away from its zero init) and its own section
    policy = build_policy("hold_mean", run, load_run_config(run))
    assert policy.model.mean.abs().sum().item() > 0 and policy.hold_s == 0.2
    with pytest.raises(ValueError, match="no run-time option 'tau'"):  # runtime options are the method's own
        build_policy("hold_mean", run, None, tau=8.0)

    # the lab (its API on SQLite): the trials upload, and the results tables show the method by its label
    pytest.importorskip("fastapi", reason="the lab's extras are not installed (pip install -e .[lab])")
    from backend.migrate import upgrade
    from fardp.tracking.client import trial_payload

    monkeypatch.syspath_prepend(str(Path(__file__).parent / "backend"))
    from lab_helpers import Lab

    url = f"sqlite:///{tmp_path / 'lab.sqlite'}"
    upgrade(url)
    lab = Lab(url, tmp_path / "lab")
    for t in trials:
        r = lab.post("/trials", trial_payload(t))
        assert r.status_code == 201, r.text
    meta = lab.get("/meta").json()
    assert "hold_mean" in meta["methods"] and meta["method_info"]["hold_mean"]["label"] == "Hold-the-mean policy"
    tables = lab.get("/results/tables", params={"source": "sim"}).json()["tables"]
    rows = {r["method"]: r for table in tables for r in table["rows"]}
    assert rows["hold_mean"]["label"] == "Hold-the-mean policy"
    cell = rows["hold_mean"]["cells"]["dual_button_press"]
    assert cell["n"] == 2 and cell["k"] == sum(t.outcome == "success" for t in trials), json.dumps(cell)
