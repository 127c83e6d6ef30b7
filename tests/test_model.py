"""Behaviour of the multi-frequency visual-force Transformer and its diffusion maths."""
import pytest
import torch

from fardp.diffusion import NoiseSchedule
from fardp.interfaces import GRID_HZ
from fardp.policies.common.config import FARDPConfig, TimingConfig
from fardp.policies.fardp.model import FARDPModel


def tiny_model(obs="lowdim"):
    torch.manual_seed(0)
    cfg = FARDPConfig(obs=obs, d_model=32, n_layers=2, n_heads=2, ffn_mult=2, gru_hidden=16, cnn_widths=(8, 16))
    return FARDPModel(cfg, lowdim_dim=4 if obs == "lowdim" else 0).eval()


def slow_batch(B=2, obs="lowdim"):
    g = torch.Generator().manual_seed(1)
    b = {"proprio": torch.randn(B, 2, 9, generator=g)}
    if obs == "lowdim":
        b["lowdim"] = torch.randn(B, 2, 4, generator=g)
    else:
        b["images"] = torch.randint(0, 255, (B, 2, 2, 3, 32, 32), generator=g, dtype=torch.uint8)
    return b


@pytest.mark.parametrize("mode", ["h", "l"])
@pytest.mark.parametrize("obs", ["lowdim", "images"])
def test_causal_action_force_mask(mode, obs):
    """Changing wrench samples after grid position p leaves every action at positions <= p unchanged;
    changing them at or before p changes the output."""
    m = tiny_model(obs)
    tm = m.cfg.timing
    H, warm = tm.horizon(mode), tm.force_warmup // tm.stride(mode)
    ctx = m.encode_slow(slow_batch(obs=obs))
    wrench = torch.randn(2, warm + H, 6)
    a_k = torch.randn(2, H, 9)
    pos = m.positions(mode)
    j = H // 2  # token index; its grid position p = pos[j]
    p = int(pos[j])

    def predict(w):
        with torch.no_grad():
            return m.denoise(m.encode_force(ctx, w, mode), a_k, 37, mode)

    base = predict(wrench)
    after = wrench.clone()
    after[:, warm + j + 1:] += torch.randn_like(after[:, warm + j + 1:]) * 3  # samples at positions > p
    out_after = predict(after)
    upto = (pos <= p)
    assert torch.equal(base[:, upto], out_after[:, upto]), "future force leaked into actions <= p"
    assert not torch.allclose(base[:, ~upto], out_after[:, ~upto])
    before = wrench.clone()
    before[:, warm + j] += 3.0  # the sample at position p itself
    assert not torch.allclose(base[:, upto], predict(before)[:, upto])


def test_action_prefix_matches_full_chunk():
    """The causal action mask makes a prefix's prediction identical to the same positions of the full chunk."""
    m = tiny_model()
    ctx = m.encode_slow(slow_batch())
    w = torch.randn(2, 6 + 48, 6)
    a = torch.randn(2, 48, 9)
    with torch.no_grad():
        full = m.denoise(m.encode_force(ctx, w, "h"), a, 99, "h")
        pre = m.denoise(m.encode_force(ctx, w[:, :6 + 20], "h", n=20), a[:, :20], 99, "h")
    torch.testing.assert_close(pre, full[:, :20], atol=1e-5, rtol=1e-5)


def test_low_frequency_positions_are_high_frequency_at_stride_3():
    m = tiny_model()
    tm = m.cfg.timing
    ph, pl = m.positions("h"), m.positions("l")
    assert torch.equal(pl, ph[::3]) and len(pl) == 16 and len(ph) == 48
    assert tm.horizon_h / GRID_HZ == pytest.approx(1.6)
    assert tm.horizon_l * tm.stride_l / GRID_HZ == pytest.approx(1.6)
    with pytest.raises(ValueError, match="horizon_h"):
        TimingConfig(horizon_h=40)


def test_eq2_round_trip_all_timesteps():
    s = NoiseSchedule(100)
    x0 = torch.randn(100, 16, 9)
    eps = torch.randn(100, 16, 9)
    k = torch.arange(100)
    x_k = s.add_noise(x0, eps, k)
    torch.testing.assert_close(s.eps_from_x(x_k, x0, k), eps, atol=2e-3, rtol=1e-4)
    # the schedule is squaredcos_cap_v2: alpha_bar falls from ~1 to ~0 monotonically
    assert s.alpha_bar[0] > 0.999 and s.alpha_bar[-1] < 1e-3 and torch.all(s.alpha_bar[1:] < s.alpha_bar[:-1])


def test_ddim_eta0_is_deterministic():
    m = tiny_model()
    ctx = m.encode_slow(slow_batch())
    f = m.encode_force(ctx, torch.randn(2, 2 + 16, 6), "l")
    noise = torch.randn(2, 16, 9, generator=torch.Generator().manual_seed(5))
    a = m.sample(f, noise.clone(), "l", steps=10)
    b = m.sample(f, noise.clone(), "l", steps=10)
    assert torch.equal(a, b)
    c = m.sample(f, torch.randn(2, 16, 9), "l", steps=10)
    assert not torch.allclose(a, c)


def test_ddim_with_an_oracle_denoiser_returns_the_clean_sample():
    s = NoiseSchedule(100)
    x0 = torch.randn(3, 16, 9)
    out = s.ddim_sample(lambda x, k: x0, torch.randn(3, 16, 9), 10)
    torch.testing.assert_close(out, x0)
    assert s.ddim_timesteps(10)[0] == 99 and s.ddim_timesteps(10)[-1] == 0 and s.ddim_timesteps(1) == [99]


@pytest.mark.parametrize("mode", ["h", "l"])
def test_fused_extend_and_denoise_equals_separate_calls(mode):
    m = tiny_model()
    tm = m.cfg.timing
    warm = tm.force_warmup // tm.stride(mode)
    ctx = m.encode_slow(slow_batch())
    w = torch.randn(2, warm + 12, 6)
    a = torch.randn(2, 12, 9)
    with torch.no_grad():
        f8 = m.encode_force(ctx, w, mode, n=8)
        ref = m.denoise(m.extend_force(ctx, f8, w[:, warm + 8:warm + 12], mode), a, 40, mode)
        out, f12 = m.denoise_extending(ctx, f8, w[:, warm + 8:warm + 12], a, 40, mode)
        torch.testing.assert_close(out, ref, atol=1e-5, rtol=1e-5)
        torch.testing.assert_close(m.denoise(f12, a, 40, mode), ref, atol=1e-5, rtol=1e-5)  # the returned context is the same
        out0, _ = m.denoise_extending(ctx, None, w[:, :warm + 12], a, 40, mode)  # starting a context
        torch.testing.assert_close(out0, ref, atol=1e-5, rtol=1e-5)


# ----- the batch-1 inference path (issue 46): the same arithmetic, less of it -------------------------------------
def _chunk_state(m, mode, n=12):
    """A slow context, a force context of n - 1 tokens, the next wrench sample and a noisy prefix of n actions."""
    tm = m.cfg.timing
    warm = tm.force_warmup // tm.stride(mode)
    ctx = m.encode_slow(slow_batch(B=1))
    g = torch.Generator().manual_seed(3)
    w = torch.randn(1, warm + n, 6, generator=g)
    return ctx, m.encode_force(ctx, w[:, :warm + n - 1], mode, n=n - 1), w[:, warm + n - 1:], torch.randn(1, n, 9, generator=g)


@pytest.mark.parametrize("mode", ["h", "l"])
def test_newest_only_is_the_last_row_of_the_full_prediction(mode):
    """The last block may compute only the newest action's row: every call that offers it gives the last row of
    the full result (to float rounding) and the same extended force context, bit for bit."""
    m = tiny_model()
    ctx, f, w1, a = _chunk_state(m, mode)
    with torch.no_grad():
        full, f_full = m.denoise_extending(ctx, f, w1, a, 99, mode)
        new, f_new = m.denoise_extending(ctx, f, w1, a, 99, mode, newest_only=True)
        assert new.shape == (1, 1, 9)
        torch.testing.assert_close(new, full[:, -1:], atol=1e-5, rtol=1e-5)
        assert all(torch.equal(x.k, y.k) and torch.equal(x.v, y.v) for x, y in zip(f_full.kv, f_new.kv))
        torch.testing.assert_close(m.denoise(f_full, a, 40, mode, newest_only=True), m.denoise(f_full, a, 40, mode)[:, -1:],
                                   atol=1e-5, rtol=1e-5)
        for steps in (1, 10):
            torch.testing.assert_close(m.sample(f_full, a, mode, steps, newest_only=True), m.sample(f_full, a, mode, steps)[:, -1:],
                                       atol=1e-5, rtol=1e-5)
            ext_new, _ = m.sample_extending(ctx, f, w1, a, mode, steps, newest_only=True)
            ext_full, _ = m.sample_extending(ctx, f, w1, a, mode, steps)
            torch.testing.assert_close(ext_new, ext_full[:, -1:], atol=1e-5, rtol=1e-5)
            assert not torch.allclose(ext_full[:, 0], ext_full[:, -1])  # the last row is not any row


def test_the_cached_time_embedding_follows_the_parameters():
    """Sampling keeps time_mlp's output per timestep; an optimiser step or a load of other weights must not leave a
    stale one behind (the next sample equals a freshly built model's)."""
    m = tiny_model()
    ctx, f, w1, a = _chunk_state(m, "h")
    with torch.no_grad():
        first = m.denoise(m.extend_force(ctx, f, w1, "h"), a, 99, "h")
        assert torch.equal(first, m.denoise(m.extend_force(ctx, f, w1, "h"), a, 99, "h"))  # cached: same result
    loss = m.time_mlp(torch.randn(4, m.cfg.d_model)).pow(2).sum()
    loss.backward()
    torch.optim.SGD(m.time_mlp.parameters(), lr=0.5).step()
    with torch.no_grad():
        stepped = m.denoise(m.extend_force(ctx, f, w1, "h"), a, 99, "h")
    assert not torch.allclose(first, stepped)
    fresh = tiny_model()
    fresh.load_state_dict(m.state_dict())
    with torch.no_grad():
        torch.testing.assert_close(fresh.denoise(fresh.extend_force(ctx, f, w1, "h"), a, 99, "h"), stepped, atol=0, rtol=0)
    m.load_state_dict(tiny_model().state_dict())  # back to the first weights, loaded into the same parameters
    with torch.no_grad():
        assert torch.equal(m.denoise(m.extend_force(ctx, f, w1, "h"), a, 99, "h"), first)


def test_a_mask_first_built_by_the_runtime_serves_a_training_step():
    """The attention masks are built once per shape and shared. One first built under inference mode (the runtime)
    must still be usable where autograd saves it for backward (a training step with the same shapes)."""
    m = tiny_model()
    tm = m.cfg.timing
    batch = slow_batch(B=1)
    w = torch.randn(1, tm.force_warmup + 48, 6)
    a = torch.randn(1, 48, 9)
    with torch.inference_mode():
        ctx = m.encode_slow(batch)
        m.denoise(m.encode_force(ctx, w, "h"), a, 10, "h")
    m.train()
    ctx = m.encode_slow(batch)
    m.denoise(m.encode_force(ctx, w, "h"), a, 10, "h").sum().backward()
    assert m.blocks[0].qkv.weight.grad is not None


def test_one_wrench_sample_through_the_gru_cell_equals_the_sequence_op():
    """A control step appends one wrench sample: the GRU's cell gives the same state and token, bit for bit, as the
    one-step sequence op it replaces."""
    m = tiny_model()
    enc = m.force_encoders["h"]
    w = torch.randn(1, 9, 6)
    with torch.no_grad():
        tokens, state = enc(w[:, :8])
        one, s1 = enc(w[:, 8:], state)
        h, last = enc.gru(w[:, 8:], state)
        assert torch.equal(s1, last) and torch.equal(one, enc.proj(h))
        whole, _ = enc(w)
        torch.testing.assert_close(one, whole[:, -1:], atol=1e-6, rtol=1e-6)


def test_the_additive_mask_attends_as_the_boolean_one():
    """Blocks take SDPA's additive float mask, built once, instead of the boolean one: the same outputs and gradients."""
    from fardp.nn.transformer import Block, additive_mask

    torch.manual_seed(0)
    blk = Block(32, 2, 2, 0.0)
    x = torch.randn(3, 5, 32, requires_grad=True)
    mask = torch.rand(5, 5) > 0.4
    mask[:, 0] = True
    out_bool, _ = blk(x, None, mask)
    (g_bool,) = torch.autograd.grad(out_bool.square().sum(), x)
    out_add, _ = blk(x, None, additive_mask(mask))
    (g_add,) = torch.autograd.grad(out_add.square().sum(), x)
    assert torch.equal(out_bool, out_add) and torch.equal(g_bool, g_add)
    assert not torch.equal(out_bool, blk(x, None, None)[0])  # the mask does mask


@pytest.mark.parametrize("mode", ["h", "l"])
def test_the_one_call_step_computes_only_new_rows_and_gives_the_full_result(mode):
    """Control step after control step on one chunk's noise at k = K, the one-call sampler keeps the action rows'
    K/V and computes only the new rows; the newest action equals a fresh full pass over the whole prefix (to float
    rounding), step after step, and the force context stays the one a full pass builds."""
    m = tiny_model()
    tm = m.cfg.timing
    warm = tm.force_warmup // tm.stride(mode)
    ctx = m.encode_slow(slow_batch(B=1))
    g = torch.Generator().manual_seed(4)
    w = torch.randn(1, warm + 16, 6, generator=g)
    a_K = torch.randn(1, 16, 9, generator=g)
    rows = {"n": 0}
    original = m.action_tokens

    def counted(a, *args, **kw):
        rows["n"] += a.shape[1]
        return original(a, *args, **kw)

    with torch.no_grad():
        f_inc, f_full = None, None
        for n, start in ((3, 0), (4, 3), (5, 4), (7, 5), (8, 7)):  # one row at a time, and a jump of two
            chunk = w[:, :warm + n] if start == 0 else w[:, warm + start:warm + n]
            rows["n"] = 0
            m.action_tokens = counted
            newest, f_inc = m.sample_extending(ctx, f_inc, chunk, a_K[:, :n], mode, 1, newest_only=True)
            m.action_tokens = original
            full, f_full = m.sample_extending(ctx, f_full, chunk, a_K[:, :n], mode, 1)
            torch.testing.assert_close(newest, full[:, -1:], atol=1e-5, rtol=1e-5)
            assert rows["n"] == (n if start == 0 else n - start)  # only the new action rows were embedded
            for a, b in zip(f_inc.kv, f_full.kv):
                torch.testing.assert_close(a.k, b.k, atol=1e-5, rtol=1e-5)
        # another chunk's noise (or another timestep) starts afresh rather than reusing the rows
        other = torch.randn(1, 16, 9, generator=g)
        _, f_other = m.sample_extending(ctx, f_full, w[:, warm + 8:warm + 9], other[:, :9], mode, 1)
        fresh, _ = m.denoise_extending(ctx, f_inc, w[:, warm + 8:warm + 9], other[:, :9], 99, mode, newest_only=True)
        ref, _ = m.denoise_extending(ctx, f_full, w[:, warm + 8:warm + 9], other[:, :9], 99, mode)
        torch.testing.assert_close(fresh, ref[:, -1:], atol=1e-5, rtol=1e-5)
        at_40, _ = m.denoise_extending(ctx, f_inc, w[:, warm + 8:warm + 9], a_K[:, :9], 40, mode, newest_only=True)
        ref_40, _ = m.denoise_extending(ctx, f_full, w[:, warm + 8:warm + 9], a_K[:, :9], 40, mode)
        torch.testing.assert_close(at_40, ref_40[:, -1:], atol=1e-5, rtol=1e-5)


def test_the_one_call_cache_never_serves_rows_of_other_noise():
    """The cached action rows belong to one noisy chunk: noise written anew into the same tensor (or drawn into a
    freed tensor's memory, which the cache holds so the address cannot come back) gets the full result."""
    m = tiny_model()
    ctx, f, w1, _ = _chunk_state(m, "h", n=6)
    noise = torch.randn(1, 16, 9)
    w = torch.randn(1, 1, 6)
    with torch.no_grad():
        _, f_inc = m.denoise_extending(ctx, f, w1, noise[:, :6], 99, "h", newest_only=True)
        noise.normal_()  # the same memory, other noise
        got, _ = m.denoise_extending(ctx, f_inc, w, noise[:, :7], 99, "h", newest_only=True)
        ref, _ = m.denoise_extending(ctx, f_inc, w, noise[:, :7], 99, "h")
        torch.testing.assert_close(got, ref[:, -1:], atol=1e-5, rtol=1e-5)
        assert f_inc.actions.storage.data_ptr() == noise.untyped_storage().data_ptr()  # held by the cache
