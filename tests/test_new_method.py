"""A new method needs only its own package (issue 24): one registered from this test, in a folder of its own
outside fardp/, trains and evaluates through the same doors as the shipped ones (the pipeline's stages, the
shared trainer, ``build_policy``) with no edit anywhere else."""
from __future__ import annotations

import sys
import textwrap

import pytest

PACKAGE = {
    "__init__.py": "",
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
            def __init__(self, model):
                self.model = model

            def reset(self, seed=None):
                pass

            def act(self, obs):
                return PolicyStep(target=obs["tcp_pose"].copy(), hold=1 / 10,
                                  info={"mean_norm": float(self.model.mean.norm())})


        def policy_from_run(run_dir, cfg=None, seed=0):
            model, _, _, _ = load_network(RunDir(run_dir).find("stage1", method_checkpoint_name("hold_mean")))
            return HoldPolicy(model)
        ''',
}


@pytest.fixture
def hold_mean(tmp_path, monkeypatch):
    from fardp.policies import registry

    pkg = tmp_path / "plugins" / "hold_mean_method"
    pkg.mkdir(parents=True)
    for name, text in PACKAGE.items():
        (pkg / name).write_text(textwrap.dedent(text))
    monkeypatch.syspath_prepend(str(tmp_path / "plugins"))
    registry.register("hold_mean", registry.MethodSpec(
        config="fardp.policies.regression.config:RegressionConfig",  # no section of its own: none is read
        model="hold_mean_method.model:MeanActionModel", policy="hold_mean_method.policy:policy_from_run",
        stages={"stage1": registry.BASELINE_STAGE}, summary="test method: hold the pose"))
    yield "hold_mean"
    registry.METHODS.pop("hold_mean")
    for mod in [m for m in sys.modules if m.startswith("hold_mean_method")]:
        del sys.modules[mod]


def test_a_method_registered_from_its_own_package_trains_and_evaluates_through_the_pipeline(hold_mean, tmp_path):
    from fardp.policies.registry import build_policy, method_names
    from fardp.experiment import load_run_config
    from fardp.pipeline import JobSpec, run_pipeline
    from fardp.records import load_trials

    assert hold_mean in method_names()
    run = tmp_path / "run"
    spec = JobSpec(task="dual_button_press", method=hold_mean, preset="tiny", seed=0,
                   overrides=["stage1.steps=30"])
    results = run_pipeline(spec, run)
    assert results["stage2"]["skipped"] and results["stage3"]["skipped"]  # stages it does not declare
    assert (run / "stage1" / "hold_mean.pt").exists() and results["stage1"]["final"]["step"] == 30
    trials = load_trials(run / "eval" / "trials")
    assert len(trials) == 2 and {t.method for t in trials} == {hold_mean}
    # the policy loaded the trained weights (the mean moved away from its zero init)
    policy = build_policy(hold_mean, run, load_run_config(run))
    assert policy.model.mean.abs().sum().item() > 0
    with pytest.raises(ValueError, match="no run-time option 'tau'"):  # runtime options are the method's own
        build_policy(hold_mean, run, None, tau=8.0)
