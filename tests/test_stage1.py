"""Stage 1 training: it learns, it keeps both modes, it resumes exactly, it stores its config."""
import json

import numpy as np
import pytest
import torch

from fardp.cli import main as cli_main
from fardp.data.synthetic import write_two_mode_dataset
from fardp.experiment import load_experiment
from fardp import rundir
from fardp.experiment import load_stage1
from fardp.data.windows import to_torch
from fardp.training.stage1 import Stage1Trainer


@pytest.fixture(scope="module")
def two_mode(tmp_path_factory):
    return write_two_mode_dataset(tmp_path_factory.mktemp("syn") / "d.zarr", episodes=16)


def fixed_loss(model, windows, normalizer, n_batches=4):
    """Mean Stage 1 loss on fixed batches with fixed noise (comparable before/after training)."""
    model.eval()
    g = torch.Generator().manual_seed(123)
    rng = np.random.default_rng(7)
    with torch.no_grad():
        losses = [model.compute_loss(to_torch(windows.batch(rng.integers(0, len(windows), 64), normalizer)), g)[0].item()
                  for _ in range(n_batches)]
    model.train()
    return float(np.mean(losses))


@pytest.mark.slow
def test_stage1_lowers_loss_and_keeps_both_modes(two_mode, tmp_path):
    cfg = load_experiment("tiny", ["stage1.steps=700", "stage1.lr=1e-3", "model.d_model=64", "model.n_heads=4",
                                   "stage1.ema_decay=0.99", "stage1.ckpt_every=100000"])
    tr = Stage1Trainer(cfg, two_mode, tmp_path, show_progress=False)
    before = fixed_loss(tr.model, tr.windows, tr.normalizer)
    tr.train()
    model = tr.state.ema.model
    after = fixed_loss(model, tr.windows, tr.normalizer)
    assert after * 10 <= before, f"loss only went from {before:.3f} to {after:.3f}"

    # Sample one observation with 64 noises: the y offsets must split into both modes (+-0.05), not the mean 0.
    b = to_torch(tr.windows.batch(np.zeros(64, dtype=int)))
    with torch.no_grad():
        ctx = model.encode_slow(b)
        for mode, wk in (("l", "wrench_l"), ("h", "wrench_h")):
            H = cfg.model.timing.horizon(mode)
            x = model.sample(model.encode_force(ctx, b[wk], mode),
                             torch.randn(64, H, 9, generator=torch.Generator().manual_seed(3)), mode, steps=10)
            y = tr.normalizer.unnormalize("action", x)[:, H // 2:, 1].mean(1).numpy()
            near_pos, near_neg = np.mean(np.abs(y - 0.05) < 0.02), np.mean(np.abs(y + 0.05) < 0.02)
            assert near_pos > 0.2 and near_neg > 0.2, f"mode {mode}: +{near_pos:.2f} / -{near_neg:.2f}"
            assert near_pos + near_neg > 0.7, f"mode {mode}: too many samples between the modes: {np.round(y, 3)}"


def test_resume_matches_uninterrupted_run(two_mode, tmp_path):
    over = ["stage1.steps=12", "stage1.log_every=1", "stage1.ckpt_every=6", "stage1.warmup_steps=3"]
    cfg = load_experiment("tiny", over)
    straight = []
    Stage1Trainer(cfg, two_mode, tmp_path / "a", show_progress=False).train(lambda m: straight.append(m["loss"]))
    first, second = [], []
    Stage1Trainer(cfg, two_mode, tmp_path / "b", show_progress=False).train(lambda m: first.append(m["loss"]), stop_at=6)
    resumed = Stage1Trainer(cfg, two_mode, tmp_path / "b", show_progress=False)  # a new process would do the same
    assert resumed.state.step == 6
    resumed.train(lambda m: second.append(m["loss"]))
    np.testing.assert_allclose(first + second, straight, rtol=1e-6, atol=1e-7)
    a = rundir.load(tmp_path / "a" / "stage1.pt")["state"]["ema"]["model"]
    b = rundir.load(tmp_path / "b" / "stage1.pt")["state"]["ema"]["model"]
    for k in a:
        torch.testing.assert_close(a[k], b[k])


def test_checkpoint_stores_config_verbatim_and_is_atomic(two_mode, tmp_path):
    cfg = load_experiment("tiny", ["stage1.steps=4", "model.d_model=48", "model.n_heads=4"])
    Stage1Trainer(cfg, two_mode, tmp_path, show_progress=False).train()
    model, normalizer, cfg2, ck = load_stage1(tmp_path / "stage1.pt")
    assert cfg2 == cfg and ck["config"]["model"]["d_model"] == 48
    assert normalizer.stats["action"]["scale"][3:].tolist() == [1.0] * 6  # 6D rotation is not rescaled
    assert not list(tmp_path.glob(".*tmp*")), "a temporary checkpoint file was left behind"


def test_cli_train_stage1(two_mode, tmp_path, capsys):
    rc = cli_main(["train", "stage1", "--config", "tiny", "--data", str(two_mode), "--out", str(tmp_path), "--quiet",
                   "stage1.steps=3"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["final"]["step"] == 3 and (tmp_path / "stage1" / "stage1.pt").exists()  # the run folder's layout
    assert (tmp_path / "config.yaml").exists()  # the command's resolved config


def test_cli_rejects_unknown_override(two_mode, tmp_path, capsys):
    rc = cli_main(["train", "stage1", "--config", "tiny", "--data", str(two_mode), "--out", str(tmp_path), "model.widht=3"])
    assert rc == 2 and "model.widht" in capsys.readouterr().err


def test_every_trainer_draws_its_batches_through_the_augmenting_sampler(two_mode, tmp_path, monkeypatch):
    """Stage 1, Stage 3 and the baselines see the data options (start windows, scene and wrench noise) only if
    they draw through ``WindowDataset.training_batch``; a trainer that sliced windows itself would skip them."""
    from fardp.data.windows import WindowDataset
    from fardp.training.baseline import NetworkTrainer
    from fardp.training.stage3 import Stage3Trainer

    calls = []
    real = WindowDataset.training_batch
    monkeypatch.setattr(WindowDataset, "training_batch", lambda self, *a, **k: calls.append(1) or real(self, *a, **k))
    cfg = load_experiment("tiny", ["stage1.steps=2", "stage3.optim.steps=2", "data.wrench_noise_std=0.2"])
    tr = Stage1Trainer(cfg, two_mode, tmp_path / "s1", show_progress=False)
    tr.train()
    assert len(calls) == 2
    Stage3Trainer(cfg, tmp_path / "s1" / "stage1.pt", two_mode, tmp_path / "s3", show_progress=False).train()
    assert len(calls) == 4
    NetworkTrainer(cfg, "regression", two_mode, tmp_path / "reg", show_progress=False).train()
    assert len(calls) == 6
