"""What distinguishes the baselines: DP ignores the wrench, RDP's fast decoder reacts to it (causally), and on
a two-mode toy target the regression policy returns the mean while the diffusion policies return modes."""
import numpy as np
import pytest
import torch

from fardp.data.synthetic import SyntheticObsStream, write_two_mode_dataset
from fardp.data.windows import WRENCH_H, Normalizer
from fardp.experiment import load_experiment
from fardp.policies.dp.model import DPModel
from fardp.policies.dp.runtime import DPPolicy
from fardp.policies.rdp.model import RDPModel
from fardp.policies.rdp.runtime import RDPPolicy
from fardp.training.baseline import NetworkTrainer
from fardp.data.windows import to_torch


def identity_normalizer(lowdim_dim=3):
    z9, o9 = np.zeros(9), np.ones(9)
    return Normalizer({"action": {"shift": z9, "scale": o9 * 0.1}, "proprio": {"shift": z9, "scale": o9},
                       "wrench": {"shift": np.zeros(6), "scale": np.ones(6)},
                       "lowdim": {"shift": np.zeros(lowdim_dim), "scale": np.ones(lowdim_dim)}})


def tiny_cfg():
    return load_experiment("tiny", ["baselines.dp.ddim_steps=3", "baselines.rdp.ddim_steps=3"])


class WrenchOverride:
    """The same observation stream with the wrench replaced by a strong, different signal."""

    def __init__(self, stream, seed=1):
        self.stream, self.rng = stream, np.random.default_rng(seed)

    def obs(self, t):
        o = self.stream.obs(t)
        o["wrench"] = self.rng.normal(0, 20.0, o["wrench"].shape)
        return o


def targets(policy, stream, steps=14, start=1.0):
    out, t = [], start
    for _ in range(steps):
        st = policy.act(stream.obs(t))
        out.append(st.target)
        t += st.hold
    return np.array(out)


def test_dp_ignores_the_wrench():
    cfg = tiny_cfg()
    torch.manual_seed(0)
    model = DPModel.build(cfg, lowdim_dim=3, n_cameras=2)
    a = targets(DPPolicy(model, identity_normalizer(), seed=3), SyntheticObsStream(0))
    b = targets(DPPolicy(model, identity_normalizer(), seed=3), WrenchOverride(SyntheticObsStream(0)))
    np.testing.assert_array_equal(a, b)
    assert len(np.unique(a[:, 0])) > 1  # it does act: the chunk is executed step by step


def test_rdp_fast_decoder_reacts_to_the_wrench_causally():
    cfg = tiny_cfg()
    torch.manual_seed(0)
    model = RDPModel.build(cfg, lowdim_dim=3, n_cameras=2)
    a = targets(RDPPolicy(model, identity_normalizer(), seed=3), SyntheticObsStream(0))
    b = targets(RDPPolicy(model, identity_normalizer(), seed=3), WrenchOverride(SyntheticObsStream(0)))
    assert np.abs(a - b).max() > 1e-4, "the fast decoder ignored the wrench"
    # causality: wrench samples after action p do not change actions <= p
    latent = torch.randn(2, cfg.baselines.rdp.latent_steps, cfg.baselines.rdp.latent_dim)
    w = torch.randn(2, cfg.model.timing.force_warmup + 48, 6)
    w2 = w.clone()
    p = 20
    w2[:, cfg.model.timing.force_warmup + p + 1:] += 5.0
    x, x2 = model.decode(latent, w), model.decode(latent, w2)
    torch.testing.assert_close(x[:, :p + 1], x2[:, :p + 1])
    assert (x[:, p + 1:] - x2[:, p + 1:]).abs().max() > 1e-4


@pytest.mark.parametrize("method,reacts", [("implicit_rdp", True), ("wrench_blind", False)])
def test_the_wrench_blind_ablation_ignores_the_wrench_where_implicit_rdp_reacts(method, reacts):
    """The ablation differs from ImplicitRDP in one thing only: no force information reaches the network,
    neither in the training loss nor at run time (same weights: only the wrench input path differs)."""
    from fardp.policies.backbone import fixed_mode_policy
    from fardp.policies.implicit_rdp.model import ImplicitRDPModel
    from fardp.policies.wrench_blind.model import WrenchBlindModel

    cfg = load_experiment("tiny", [])
    torch.manual_seed(0)
    net = (WrenchBlindModel if method == "wrench_blind" else ImplicitRDPModel).build(cfg, lowdim_dim=3, n_cameras=2)

    def run(stream):
        return targets(fixed_mode_policy(net, identity_normalizer(), cfg, "h", seed=3, steps=2), stream, steps=20)

    moved = np.abs(run(SyntheticObsStream(0)) - run(WrenchOverride(SyntheticObsStream(0)))).max()
    assert (moved > 1e-5) == reacts, moved
    batch = to_torch(_toy_batch(cfg, net))
    loud = dict(batch, **{WRENCH_H: batch[WRENCH_H] + 50.0})
    g = lambda: torch.Generator().manual_seed(1)  # noqa: E731
    same_loss = torch.isclose(net.compute_loss(batch, g())[0], net.compute_loss(loud, g())[0]).item()
    assert same_loss != reacts  # the training loss sees the wrench only when the method does


def _toy_batch(cfg, net, B=4):
    """A normalised training batch of the tiny config's shapes (random values: only the wrench matters)."""
    from fardp.data.windows import ACTION_H, ACTION_L, LOWDIM, PROPRIO, WRENCH_L

    tm, rng = cfg.model.timing, np.random.default_rng(0)
    warm = {m: net.force_encoders[m].warmup for m in ("h", "l")}
    shapes = {ACTION_H: (B, tm.horizon_h, 9), ACTION_L: (B, tm.horizon_l, 9), PROPRIO: (B, tm.obs_steps, 9),
              WRENCH_H: (B, warm["h"] + tm.horizon_h, 6), WRENCH_L: (B, warm["l"] + tm.horizon_l, 6),
              LOWDIM: (B, tm.obs_steps, 3)}
    return {k: rng.normal(size=shape).astype(np.float32) for k, shape in shapes.items()}


# ----- two modes: the regression policy averages them, the diffusion policies keep them ----------------------
# one thread: on a shared 2-core machine two threads per process oversubscribe the cores (50x slower steps)
MODE_OVERRIDES = ["stage1.threads=1", "stage1.lr=3e-3", "stage1.batch_size=32", "stage1.warmup_steps=20",
                  "stage1.ema_decay=0.99", "stage1.ckpt_every=100000", "stage1.log_every=100000"]


@pytest.fixture(scope="module")
def two_mode(tmp_path_factory):
    return write_two_mode_dataset(tmp_path_factory.mktemp("two_mode") / "d.zarr", episodes=12)


def sample_offsets(method, tr, n=48):
    """The y offset (m) of the second half of the chunk for n draws at one observation."""
    model = tr.state.ema.model.eval()
    b = to_torch(tr.windows.batch(np.zeros(n, dtype=int), tr.normalizer))
    g = torch.Generator().manual_seed(5)
    with torch.no_grad():
        if method == "dp":
            chunk = model.sample_chunk(b, torch.randn(n, 16, 9, generator=g))
        elif method == "rdp":  # the slow latent diffusion draws the mode; the fast decoder follows it
            rc = model.rcfg
            chunk = model.decode(model.sample_latent(b, torch.randn(n, rc.latent_steps, rc.latent_dim, generator=g)),
                                 b[WRENCH_H])
        else:
            fctx = model.encode_force(model.encode_slow(b), b[WRENCH_H], "h")
            chunk = model.sample(fctx, torch.randn(n, 48, 9, generator=g), "h", steps=10)
    y = tr.normalizer.unnormalize("action", chunk)[:, chunk.shape[1] // 2:, 1].mean(1).numpy()
    return y


# ImplicitRDP is the FA-RDP Transformer trained in mode h alone; with x-prediction and the eps-loss its
# high-noise region trains slowly, so it gets a wider model and a gentler learning rate (as tests/test_stage1.py).
TRANSFORMER = ["model.d_model=64", "model.n_heads=4", "stage1.lr=1e-3", "stage1.batch_size=64"]


@pytest.mark.slow
@pytest.mark.parametrize("method,steps,extra", [("regression", 150, []), ("dp", 1500, []), ("rdp", 1500, []),
                                                ("implicit_rdp", 1000, TRANSFORMER)])
def test_regression_returns_the_mean_diffusion_returns_modes(method, steps, extra, two_mode, tmp_path):
    cfg = load_experiment("tiny", MODE_OVERRIDES + [f"stage1.steps={steps}", *extra])
    tr = NetworkTrainer(cfg, method, two_mode, tmp_path, show_progress=False)
    if method == "regression":
        tr.train()
        y = sample_offsets(method, tr)
    else:
        # The draws are looked at after every tenth of the training (one trainer stopped and continued: the
        # same lr schedule and batches), and the first look that keeps both modes ends it. On the 2-core dev
        # machine RDP kept them at 300 steps of 1500, ImplicitRDP at 500 of 1000, DP at 1050 of 1500 (about
        # half the suite time of this test). A policy that averages the modes, or scatters its draws, passes
        # no look and fails at the last step as before; each look is a policy (the EMA model of its step).
        for k in range(1, 11):
            tr.train(stop_at=steps * k // 10)
            y = sample_offsets(method, tr)
            if _keeps_both_modes(y):
                break
    near_pos, near_neg = _near_modes(y)
    if method == "regression":
        assert np.all(np.abs(y) < 0.02), f"regression should return the mean offset 0, got {np.round(y, 3)}"
    else:
        assert near_pos > 0.2 and near_neg > 0.2, f"{method}: +{near_pos:.2f} / -{near_neg:.2f}: {np.round(y, 3)}"
        assert near_pos + near_neg > 0.5, f"{method}: too many samples between the modes: {np.round(y, 3)}"


def _near_modes(y):
    """The fractions of draws within 2 cm of the +5 cm and of the -5 cm mode."""
    return np.mean(np.abs(y - 0.05) < 0.02), np.mean(np.abs(y + 0.05) < 0.02)


def _keeps_both_modes(y) -> bool:
    near_pos, near_neg = _near_modes(y)
    return near_pos > 0.2 and near_neg > 0.2 and near_pos + near_neg > 0.5
