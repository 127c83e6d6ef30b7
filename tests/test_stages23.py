"""Stage 2 (indicator) and Stage 3 (MCD) on synthetic data."""
import numpy as np
import pytest
import torch

from fardp.data.synthetic import write_two_condition_dataset
from fardp.experiment import checkpoint_config, load_experiment
from fardp import rundir
from fardp.data.windows import to_torch
from fardp.policies.fardp.indicator import load_indicator
from fardp.training.stage1 import Stage1Trainer
from fardp.training.stage2 import Stage2Trainer
from fardp.training.stage3 import Stage3Trainer, load_student


@pytest.fixture(scope="module")
def trained_stage1(tmp_path_factory):
    root = tmp_path_factory.mktemp("s23")
    data = write_two_condition_dataset(root / "d.zarr", episodes=24)
    cfg = load_experiment("tiny", ["stage1.steps=500", "stage1.lr=1e-3", "model.d_model=64", "model.n_heads=4",
                                   "stage1.ema_decay=0.99", "stage1.ckpt_every=100000", "data.calib_fraction=0.34"])
    Stage1Trainer(cfg, data, root, show_progress=False).train()
    return root, data


@pytest.mark.slow
def test_stage2_sigma_lower_on_multimodal_condition_and_backbone_frozen(trained_stage1, tmp_path):
    root, data = trained_stage1
    ck1 = root / "stage1.pt"
    sha_before = rundir.sha256(ck1)
    tr = Stage2Trainer(checkpoint_config(ck1, ["stage2.optim.steps=150"]), ck1, data, tmp_path, show_progress=False)
    before = {k: v.clone() for k, v in tr.backbone.state_dict().items()}
    summary = tr.train()
    for k, v in tr.backbone.state_dict().items():
        assert torch.equal(v, before[k]), f"backbone parameter {k} changed"
    assert rundir.sha256(ck1) == sha_before
    assert set(summary["calib_episodes"]).isdisjoint(rundir.load(ck1)["episodes"])  # a held-out split

    head, ck2 = load_indicator(tmp_path / "stage2.pt")
    multimodal = tr.calib.arrays["lowdim"][:, -1, 0] > 0  # condition flag in the low-dim observation
    e = tr.e.numpy()
    assert e[multimodal].mean() > 3 * e[~multimodal].mean(), "the frozen sampler should spread on the two-mode condition"
    with torch.no_grad():
        sigma = head.sigma(tr.tokens).numpy()
    assert np.median(sigma[multimodal]) < np.median(sigma[~multimodal])
    assert ck2["config"]["stage2"]["num_samples"] == 4 and ck2["parent_sha256"] == sha_before


@pytest.mark.slow
def test_stage3_one_step_beats_undistilled_one_step(trained_stage1, tmp_path):
    """Against the teacher's multi-step DDIM output (same initial noise), the distilled one-step call is
    closer than the undistilled Stage 1 model called once at k = K (the paper's Table III contrast)."""
    root, data = trained_stage1
    cfg = checkpoint_config(root / "stage1.pt", ["stage3.optim.steps=300", "stage3.optim.lr=5e-4",
                                                 "stage3.optim.ckpt_every=100"])
    tr = Stage3Trainer(cfg, root / "stage1.pt", data, tmp_path, show_progress=False)
    tr.train()
    student, _ = load_student(tmp_path / "stage3.pt")
    teacher = tr.teacher
    from fardp.data.windows import build_windows  # held-out: the calibration split is never trained on

    cal = build_windows(tr.cfg, data, "calib")
    b = to_torch(cal.batch(np.arange(len(cal)), tr.normalizer))
    noise = torch.randn(len(cal), 48, 9, generator=torch.Generator().manual_seed(0))
    with torch.no_grad():
        f_t = teacher.encode_force(teacher.encode_slow(b), b["wrench_h"], "h")
        ref = teacher.sample(f_t, noise, "h", steps=10)
        one_teacher = teacher.denoise(f_t, noise, 99, "h")
        f_s = student.encode_force(student.encode_slow(b), b["wrench_h"], "h")
        one_student = student.denoise(f_s, noise, 99, "h")
    def err(x, sel):
        return float(((x - ref)[sel] ** 2).mean())

    unimodal = torch.from_numpy(cal.arrays["lowdim"][:, -1, 0] < 0)
    everything = torch.ones_like(unimodal)
    print("one-step error vs DDIM-10: undistilled all/unimodal", err(one_teacher, everything), err(one_teacher, unimodal),
          "distilled", err(one_student, everything), err(one_student, unimodal))
    assert err(one_student, everything) < err(one_teacher, everything)
    # where the demonstrations leave one mode (as after contact), one step must come close to the teacher's DDIM
    assert err(one_student, unimodal) < 0.5 * err(one_teacher, unimodal)


def test_stage3_resumes_and_records_parent(trained_stage1, tmp_path):
    root, data = trained_stage1
    tr = Stage3Trainer(checkpoint_config(root / "stage1.pt", ["stage3.optim.steps=6", "stage3.optim.ckpt_every=3"]),
                       root / "stage1.pt", data, tmp_path, show_progress=False)
    tr.train(stop_at=3)
    tr2 = Stage3Trainer(checkpoint_config(root / "stage1.pt", ["stage3.optim.steps=6"]), root / "stage1.pt", data, tmp_path,
                        show_progress=False)
    assert tr2.state.step == 3
    ck = rundir.load(tmp_path / "stage3.pt")
    assert ck["parent_sha256"] == rundir.sha256(root / "stage1.pt") and ck["config"]["stage3"]["grid"] == [99, 79, 59, 39, 19, 0]


def test_the_first_chunk_modes_probe_runs_on_a_stage1_checkpoint(trained_stage1, capsys):
    import json

    from benchmarks.studies import first_chunk_modes

    root, data = trained_stage1
    assert first_chunk_modes.main(["--ckpt", str(root / "stage1.pt"), "--data", str(data), "--layouts", "2",
                                   "--samples", "8", "--ddim-steps", "3"]) == 0
    line = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith('{"benchmark"')][0]
    out = json.loads(line)
    rows = out["rows"]
    assert out["ddim_steps"] == 3
    assert len(rows) == 2 and all(len(r["histogram"]) == 16 and sum(r["histogram"]) <= 8 for r in rows)
    assert all(0 <= r["near_frac"] <= 1 and r["shift_mm_fresh_wrench_noise"] >= 0 for r in rows)
    assert set(out["summary"]) == {"near_frac", "demos_hit_frac", "median_shift_mm_fresh_wrench_noise",
                                   "near_frac_fresh_wrench_noise", "demos_hit_frac_fresh_wrench_noise"}
    assert all(sum(r["histogram_fresh_wrench_noise"]) <= 8 for r in rows)


def test_first_chunk_probe_groups_the_demos_of_one_layout(tmp_path):
    """With several lanes per layout the probe compares the samples with every lane of that layout."""
    from benchmarks.studies.first_chunk_modes import layout_groups
    from fardp.data.windows import LOWDIM

    class W:  # three episodes, the first two in one scene
        episode_start = np.array([0, 5, 9])
        arrays = {LOWDIM: np.concatenate([np.zeros((5, 2, 3)), np.zeros((4, 2, 3)), np.ones((3, 2, 3))])}

    assert layout_groups(W()) == [[0, 5], [9]]
