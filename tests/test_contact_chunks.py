"""benchmarks/studies/contact_chunks.py: the open-loop comparison of a network's chunks with the demonstrated ones, per
phase. A network that returns the demonstrated chunk must score zero, one that is off by a known offset must
score that offset, and "hold the pose" must score the demonstrated motion: that pins the executed span, the
normalisation and the phase split to the demonstrations' own arrays."""
import numpy as np
import pytest

from benchmarks.studies import contact_chunks as cc
from fardp.data.synthetic import write_two_condition_dataset
from fardp.data.windows import ACTION_H, ACTION_L, WRENCH_H, build_windows
from fardp.experiment import load_experiment


class Echo:
    """A 'network' whose sampler returns the window's demonstrated chunk (normalised), shifted by ``offset``."""

    def __init__(self, nz, offset_m=0.0):
        self.nz, self.offset = nz, offset_m

    def encode_slow(self, b):
        return b

    def encode_force(self, b, wrench, mode):
        return b, mode

    def sample(self, fctx, a_K, mode, steps):
        import torch

        b, mode = fctx
        a = self.nz.unnormalize("action", b[ACTION_H if mode == "h" else ACTION_L]).clone()
        a[..., 0] += self.offset
        return self.nz.normalize("action", a).to(torch.float32)


@pytest.fixture(scope="module")
def windows(tmp_path_factory):
    data = write_two_condition_dataset(tmp_path_factory.mktemp("cc") / "d.zarr", episodes=6)
    w = build_windows(load_experiment("tiny"), data, "train")
    nz = w.fit_normalizer()
    now = w.timing.force_warmup + w.timing.now_index("h")
    w.arrays[WRENCH_H][::2, now, 2] = 10.0  # every other window "in contact" (10 N at now), the rest free
    w.arrays[WRENCH_H][1::2, now, :3] = 0.0
    return w, nz


def test_a_network_that_returns_the_demonstrated_chunk_scores_zero_and_an_offset_one_its_offset(windows):
    w, nz = windows
    idx = np.arange(len(w))
    phase = cc.phase_of(w, 1.0, 3.0)
    assert (phase[::2] == "contact").all() and (phase[1::2] == "free").all()
    rows = cc.compare(w, idx, {"echo": (Echo(nz), "h", 1), "off": (Echo(nz, 0.005), "l", 10)}, nz, phase, 0)
    for ph in ("free", "contact"):
        assert rows["echo"][ph]["windows"] == (phase == ph).sum()
        assert rows["echo"][ph]["pos_mm"] == pytest.approx(0.0, abs=0.05)
        assert rows["echo"][ph]["rot_deg"] == pytest.approx(0.0, abs=0.1)
        assert rows["off"][ph]["pos_mm"] == pytest.approx(5.0, abs=0.1)
        assert rows["off"][ph]["x_mm"] == pytest.approx(5.0, abs=0.1) and rows["echo"][ph]["x_over_1mm"] == 0.0
    span = cc.executed_span(w.timing, "h")
    demo = w.arrays[ACTION_H][:, span]
    hold_mm = np.median(1000 * np.linalg.norm(demo[1::2, :, :3], axis=-1).mean(1))  # the free windows
    assert rows["echo"]["free"]["hold_pos_mm"] == pytest.approx(hold_mm, rel=1e-3)


def test_the_direction_angle_compares_motions_and_skips_windows_that_do_not_move():
    demo = np.zeros((3, 4, 9))
    demo[..., 3] = demo[..., 7] = 1.0
    demo[0, :, 0] = np.linspace(0, 0.01, 4)  # 10 mm along x
    demo[1, :, 1] = np.linspace(0, 0.01, 4)  # 10 mm along y
    pred = demo.copy()
    pred[1, :, 1], pred[1, :, 0] = 0.0, np.linspace(0, 0.01, 4)  # moves along x instead: 90 degrees off
    e = cc.chunk_errors(pred, demo)
    assert e["direction_deg"][0] == pytest.approx(0.0, abs=1e-3)
    assert e["direction_deg"][1] == pytest.approx(90.0, abs=1e-3)
    assert np.isnan(e["direction_deg"][2])  # the third demo stands still
    assert cc.executed_span(load_experiment("tiny").model.timing, "h").start == (
        load_experiment("tiny").model.timing.now_index("h") + load_experiment("tiny").model.timing.latency("h"))


def test_the_retract_share_counts_contact_windows_whose_executed_span_goes_back(windows):
    w, nz = windows
    span = cc.executed_span(w.timing, "h")
    x = w.arrays[ACTION_H][:, :, 0].copy()
    w.arrays[ACTION_H][::4, span.stop - 1, 0] -= 0.03  # every other contact window retracts 30 mm at its end
    try:
        share = cc.retract_share(w, cc.phase_of(w, 1.0, 3.0))
    finally:
        w.arrays[ACTION_H][:, :, 0] = x
    assert share["contact_windows"] == len(range(0, len(w), 2))
    assert share["back_over_20mm"] == pytest.approx(len(range(0, len(w), 4)) / share["contact_windows"], abs=1e-3)
