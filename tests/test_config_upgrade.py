"""One optimiser section per stage (``<stage>.optim``), one ``threads=N`` for all of them, and the old keys
(Stage 1's optimiser at ``stage1.*``, before issue 24) still load: presets, overrides, stored checkpoints."""
from __future__ import annotations

import copy

import pytest

from fardp.config import to_dict
from fardp.experiment import (checkpoint_config, config_from_stored, load_experiment, load_run_config, load_stage1,
                              upgrade_overrides)
from fardp.rundir import load, save_atomic


def old_shape(stored: dict) -> dict:
    """A config as checkpoints stored it before issue 24: Stage 1's optimiser keys at stage1.*, no runtime."""
    old = copy.deepcopy(stored)
    old["stage1"] = old["stage1"].pop("optim")
    old.pop("runtime")
    return old


def test_every_stage_has_an_optim_section_and_threads_sets_them_all():
    cfg = load_experiment("tiny", ["threads=3"])
    assert (cfg.stage1.optim.threads, cfg.stage2.optim.threads, cfg.stage3.optim.threads) == (3, 3, 3)
    assert cfg.stage1.optim.steps == 60  # the preset's stage1.optim.steps
    with pytest.raises(Exception, match="stage1.stepz"):
        load_experiment("tiny", ["stage1.stepz=3"])  # an unknown key still fails naming itself


def test_old_override_keys_map_to_the_new_ones():
    assert upgrade_overrides(["stage1.steps=5", "stage1.threads=1", "model.d_model=8"]) == [
        "stage1.optim.steps=5", "stage1.optim.threads=1", "model.d_model=8"]
    old = load_experiment("tiny", ["stage1.steps=5", "stage1.lr=0.01"])
    new = load_experiment("tiny", ["stage1.optim.steps=5", "stage1.optim.lr=0.01"])
    assert old == new and old.stage1.optim.steps == 5


def test_an_old_preset_file_loads(tmp_path):
    (tmp_path / "old.yaml").write_text("stage1:\n  steps: 7\n  threads: 1\nstage2:\n  optim:\n    steps: 9\n")
    cfg = load_experiment(str(tmp_path / "old.yaml"))
    assert cfg.stage1.optim.steps == 7 and cfg.stage1.optim.threads == 1 and cfg.stage2.optim.steps == 9


def test_an_old_stored_config_resolves_to_the_same_experiment():
    cfg = load_experiment("tiny", ["stage1.optim.steps=11", "runtime.tau=2"])
    stored = to_dict(cfg)
    old = old_shape(stored)
    assert "optim" not in old["stage1"] and old["stage1"]["steps"] == 11
    back = config_from_stored(old)
    assert back.stage1 == cfg.stage1 and back.model == cfg.model and back.runtime.tau is None  # runtime: default


def test_an_old_checkpoint_loads_with_its_config_and_weights(tmp_path):
    from fardp.data.synthetic import write_two_mode_dataset
    from fardp.policies.weights import load_network
    from fardp.training.stage1 import Stage1Trainer

    data = write_two_mode_dataset(tmp_path / "d.zarr", episodes=8)
    cfg = load_experiment("tiny", ["stage1.optim.steps=2", "stage1.optim.threads=1"])
    Stage1Trainer(cfg, data, tmp_path / "run", show_progress=False).train()  # a flat run: run/stage1.pt
    ck = load(tmp_path / "run" / "stage1.pt")
    ck["config"] = old_shape(ck["config"])
    save_atomic({k: v for k, v in ck.items() if k != "format"}, tmp_path / "run" / "stage1.pt")

    model, _, cfg2, _ = load_stage1(tmp_path / "run" / "stage1.pt")
    assert cfg2.stage1 == cfg.stage1 and cfg2.model == cfg.model
    assert load_run_config(tmp_path / "run").stage1.optim.steps == 2
    assert checkpoint_config(tmp_path / "run" / "stage1.pt", ["stage3.optim.steps=4"]).stage3.optim.steps == 4
    _, _, net_cfg, _ = load_network(tmp_path / "run" / "stage1.pt")
    assert net_cfg.threads == 1  # read from the old stage1.threads
