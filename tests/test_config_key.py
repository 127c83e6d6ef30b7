"""backend.config_key: a hash of what changes behaviour only."""
from __future__ import annotations

from fardp.config import to_dict
from backend.config_key import config_key, tau_of
from fardp.experiment import load_experiment


def _key(*overrides):
    return config_key(to_dict(load_experiment("tiny", list(overrides))))


def test_behavioural_keys_change_the_key_and_the_others_do_not():
    base = _key()
    assert len(base) == 12
    assert _key("stage2.tau=1.0") != base and _key("stage1.steps=61") != base
    for harmless in ("stage1.threads=2", "stage2.optim.threads=2", "demos.workers=2", "stage1.log_every=5",
                     "stage3.optim.ckpt_every=7", "stage1.device=cuda", "stage1.seed=3", "eval.trials=9",
                     "eval.seed_start=20000"):
        assert _key(harmless) == base, harmless
    assert config_key({}) is None and config_key(None) is None


def test_tau_recorded_by_the_trial_wins_over_the_config():
    assert tau_of({"stage2": {"tau": 3.5}}, {"tau": 1.05}) == 1.05
    assert tau_of({"stage2": {"tau": 3.5}}, {}) == 3.5
    assert tau_of({}, None) is None


def test_free_form_uploads_give_no_tau_rather_than_an_error():
    assert tau_of({"stage2": "fast"}, {"tau": "high"}) is None
    assert tau_of({"stage2": [1]}, {"tau": 10**400}) is None
    assert tau_of({"stage2": {"tau": True}}) is None
    assert config_key({"stage2": "fast", 1: [1, {"x": None}]}) is not None


def test_a_setting_added_later_at_its_old_behaviour_pools_with_configs_from_before_it():
    """Committed trials were made before eval.physics_shift and eval.weights existed: a new config at the value that
    runs what they ran (0, float32) gets their key; another value is a config of its own."""
    new = to_dict(load_experiment("tiny", []))
    assert new["eval"]["physics_shift"] == 0.0 and new["eval"]["weights"] == "float32"
    before = {**new, "eval": {k: v for k, v in new["eval"].items() if k not in ("physics_shift", "weights")}}
    assert config_key(new) == config_key(before)
    assert config_key({**new, "eval": {**new["eval"], "physics_shift": 0}}) == config_key(before)
    assert _key("eval.physics_shift=0.3") != config_key(before)
    assert _key("eval.weights=float16") != config_key(before)
