"""The multi-frequency visual-force Transformer (paper §IV-A), the network FA-RDP and the baselines built on
it compose (ImplicitRDP, Regression, MeanFlow, Consistency, wrench-blind): encoders, token assembly, the one
positional table, the causal action-force mask, the DDIM sampler and the diffusion loss of one mode. A method
adds its objective (``compute_loss``) and, where it has one, its own sampler.

One backbone serves both frequency modes. The mode is not a token: it selects the grid positions of
action and force tokens on one 30 Hz positional table (mode h: positions 0..47, mode l: 0, 3, ..., 45)
and the wrench encoder (E_fast^h at 30 Hz, E_fast^l at 10 Hz). The network predicts the clean action
chunk (x-prediction); the causal action-force mask lets action token p see force and action tokens at
positions <= p only, so a prefix of the chunk is predicted exactly as inside the full chunk.

Calls, top to bottom:
    ctx  = model.encode_slow(batch)               # slow tokens + their per-layer K/V, once per chunk
    fctx = model.encode_force(ctx, wrench, mode)  # force tokens' K/V, once per control step
    x0   = model.denoise(fctx, a_k, k, mode)      # one network call on a (prefix of a) noisy chunk
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import torch
import torch.nn as nn

from fardp.data.windows import IMAGES, LOWDIM, PROPRIO
from fardp.diffusion import NoiseSchedule
from fardp.diffusion.loss import weighted_eps_loss
from fardp.nn.encoders import ImageEncoder, MLPToken, WrenchGRU, sinusoidal_table, timestep_embedding
from fardp.nn.transformer import KV, Block, additive_mask
from fardp.policies.common.config import FARDPConfig

MODES = ("l", "h")


@lru_cache(maxsize=512)  # a run meets a few dozen shapes per mode; at most a few MB
def group_mask(n_slow: int, n_old: int, n_new: int, n_action: int, n_old_action: int = 0) -> torch.Tensor:
    """The attention mask of a query block [n_new force tokens | n_action action tokens] over the keys
    [slow | old force | old action | new force | action], as SDPA's additive float mask (0 = may attend, -inf =
    may not). Force tokens have chunk indices 0..n_old + n_new - 1, actions n_old_action.. (the old ones, cached
    by the one-call sampler, come first). A new force token sees every slow and old force token and the new ones
    up to itself; action p sees every slow token, the force tokens at chunk index <= p and the actions <= p (the
    causal action-force mask).

    Built once per shape and shared (callers never write into it): at batch 1, building and converting the masks
    was a twentieth of a control step. Built outside inference mode, so that a mask first made by the runtime can
    be saved for backward by a training step later."""
    with torch.inference_mode(False):
        force = torch.cat([torch.ones(n_new, n_slow + n_old, dtype=torch.bool),
                           torch.zeros(n_new, n_old_action, dtype=torch.bool),
                           torch.ones(n_new, n_new, dtype=torch.bool).tril(),
                           torch.zeros(n_new, n_action, dtype=torch.bool)], dim=1)
        p = torch.arange(n_old_action, n_old_action + n_action)[:, None]  # the action rows' chunk indices
        action = torch.cat([torch.ones(n_action, n_slow, dtype=torch.bool), torch.arange(n_old)[None] <= p,
                            torch.ones(n_action, n_old_action, dtype=torch.bool),
                            torch.arange(n_old, n_old + n_new)[None] <= p,
                            torch.ones(n_action, n_action, dtype=torch.bool).tril()], dim=1)
        return additive_mask(torch.cat([force, action], dim=0))


@dataclass
class SlowContext:
    tokens: torch.Tensor  # (B, S, d) final hidden states of the slow tokens (the indicator reads these)
    kv: list[KV]  # per layer

    def repeat(self, n: int) -> "SlowContext":
        return SlowContext(self.tokens.repeat_interleave(n, 0), [kv.repeat_batch(n) for kv in self.kv])


@dataclass
class ForceContext:
    kv: list[KV]  # per layer: slow K/V followed by force K/V
    n_slow: int
    n_force: int
    mode: str
    gru_state: torch.Tensor  # the wrench GRU's hidden state after the last force token, to extend causally
    actions: "ActionCache | None" = None  # the one-call sampler's action K/V so far (``denoise_extending``)


@dataclass
class ActionCache:
    """Per layer K/V of the first n action tokens of one noisy chunk at one timestep k, kept by the one-call
    sampler between control steps. Action p's hidden states depend only on slow tokens, force tokens <= p and
    actions <= p (the causal mask), and at a fixed (A_K, k) none of those change when later tokens arrive: so the
    next step computes only its new rows, as the force cache does for force tokens."""

    kv: list[KV]
    n: int
    k: int
    a_key: tuple  # where the noisy chunk's rows live (``noise_key``): another chunk's noise is never reused
    storage: object = None  # that memory, held so that no other tensor can be allocated at its address


def noise_key(a_k: torch.Tensor) -> tuple:
    """Identifies the noisy chunk a prefix is a view of: its memory, offset, batch, strides and, outside inference
    mode, its version (a write into it is seen). The cache holds the memory, so the address stays its own."""
    version = None if a_k.is_inference() else a_k._version
    return (a_k.untyped_storage().data_ptr(), a_k.storage_offset(), a_k.shape[0], a_k.stride(), version)


class VisualForceTransformer(nn.Module):
    @classmethod
    def build(cls, cfg, lowdim_dim: int, n_cameras: int, teacher=None) -> "VisualForceTransformer":
        """The registry's constructor, as every method's: from an experiment config's ``model`` section."""
        return cls(cfg.model, lowdim_dim=lowdim_dim, n_cameras=n_cameras)

    def __init__(self, cfg: FARDPConfig, lowdim_dim: int = 0, n_cameras: int = 2):
        super().__init__()
        self.cfg = cfg
        d, tm = cfg.d_model, cfg.timing
        self.lowdim_dim, self.n_cameras = lowdim_dim, n_cameras
        if cfg.obs == "images":
            self.image_encoder = ImageEncoder(cfg.cnn_widths, d, cfg.image_token_grid)
            self.camera_emb = nn.Parameter(torch.randn(n_cameras, d) * 0.02)
        else:
            if lowdim_dim <= 0:
                raise ValueError("the low-dim observation option needs lowdim_dim > 0")
            self.lowdim_encoder = MLPToken(lowdim_dim, d)
        self.proprio_encoder = MLPToken(9, d)
        self.obs_step_emb = nn.Parameter(torch.randn(tm.obs_steps, d) * 0.02)
        self.force_encoders = nn.ModuleDict({m: WrenchGRU(cfg.gru_hidden, d, tm.force_warmup // tm.stride(m)) for m in MODES})
        # One positional table over the shared 30 Hz grid, initialised with sinusoids and learned.
        self.grid_pos = nn.Parameter(sinusoidal_table(tm.horizon_h, d) * 0.1)
        self.type_emb = nn.Parameter(torch.randn(3, d) * 0.02)  # slow, force, action
        self.action_in = nn.Linear(cfg.action_dim, d)
        self.time_mlp = nn.Sequential(nn.Linear(d, d), nn.GELU(), nn.Linear(d, d))
        self.blocks = nn.ModuleList([Block(d, cfg.n_heads, cfg.ffn_mult, cfg.dropout) for _ in range(cfg.n_layers)])
        self.ln_out = nn.LayerNorm(d)
        self.action_out = nn.Linear(d, cfg.action_dim)
        self.schedule = NoiseSchedule(cfg.diffusion.num_train_steps, cfg.diffusion.min_noise_std)

    # ----- positions and masks -------------------------------------------------------------------
    def positions(self, mode: str, n: int | None = None) -> torch.Tensor:
        """Grid positions of the first n chunk indices of a mode: h -> i, l -> 3i."""
        tm = self.cfg.timing
        n = tm.horizon(mode) if n is None else n
        return torch.arange(n) * tm.stride(mode)

    def grid_embedding(self, mode: str, start: int, stop: int) -> torch.Tensor:
        """Rows of the positional table at chunk indices start..stop-1 of a mode: ``grid_pos[positions]``
        taken as a strided view (the same values as the gather, without building the index tensor)."""
        s = self.cfg.timing.stride(mode)
        return self.grid_pos[start * s:stop * s:s]

    # ----- 1. slow tokens -------------------------------------------------------------------------
    def slow_tokens(self, batch: dict) -> torch.Tensor:
        """Observation tokens (B, S, d): per observation step, image feature maps (or object poses) + proprio."""
        proprio = batch[PROPRIO]  # (B, h_o, 9)
        B, ho, _ = proprio.shape
        step = self.obs_step_emb[None]  # (1, h_o, d)
        tokens = [self.proprio_encoder(proprio) + step]  # (B, h_o, d)
        if self.cfg.obs == "images":
            imgs = batch[IMAGES]  # (B, h_o, C, 3, H, W)
            C = imgs.shape[2]
            t = self.image_encoder(imgs.flatten(0, 2))  # (B*h_o*C, g*g, d)
            t = t.view(B, ho, C, -1, t.shape[-1]) + self.camera_emb[None, None, :C, None] + step[:, :, None, None]
            tokens.append(t.flatten(1, 3))  # (B, h_o*C*g*g, d)
        else:
            tokens.append(self.lowdim_encoder(batch[LOWDIM]) + step)  # (B, h_o, d)
        return torch.cat(tokens, dim=1) + self.type_emb[0]

    def encode_slow(self, batch: dict) -> SlowContext:
        x = self.slow_tokens(batch)
        kvs = []
        for blk in self.blocks:
            x, kv = blk(x, None, None)  # slow tokens attend to each other only
            kvs.append(kv)
        return SlowContext(tokens=x, kv=kvs)

    # ----- 2. force tokens ------------------------------------------------------------------------
    def encode_force(self, ctx: SlowContext, wrench: torch.Tensor, mode: str, n: int | None = None) -> ForceContext:
        """wrench (B, warmup + >=n, 6) normalised -> K/V of n force tokens at the mode's grid positions."""
        n = self.cfg.timing.horizon(mode) if n is None else n
        warm = self.force_encoders[mode].warmup
        return self.extend_force(ctx, None, wrench[:, :warm + n], mode)

    def extend_force(self, ctx: SlowContext, fctx: ForceContext | None, wrench_new: torch.Tensor, mode: str) -> ForceContext:
        """Append force tokens for new wrench samples to a force context (None: start one; then the warm-up
        samples come first). Causality makes the old tokens' K/V final, so only the new ones are computed."""
        x, state = self.force_encoders[mode](wrench_new, None if fctx is None else fctx.gru_state)  # (B, T, d)
        m, T = (0 if fctx is None else fctx.n_force), x.shape[1]
        x = x + self.grid_embedding(mode, m, m + T) + self.type_emb[1]
        prefix = ctx.kv if fctx is None else fctx.kv
        S = ctx.kv[0].k.shape[2]
        # one new token sees everything before it: no mask, which is the faster attention path
        mask = None if T == 1 else group_mask(S, m, T, 0)
        # Without autograd the attention's own prefix + new K/V is the extended cache (no second copy). Under
        # autograd the cache is concatenated apart, as Stage 1 always did: one node used twice would sum the
        # gradients in another order (the same to rounding, but no longer bit for bit the same training).
        keep = not torch.is_grad_enabled()
        kvs = []
        for blk, pkv in zip(self.blocks, prefix):
            x, kv = blk(x, pkv, mask, keep_prefix=keep)
            kvs.append(kv if keep else pkv.cat(kv))
        return ForceContext(kv=kvs, n_slow=S, n_force=m + T, mode=mode, gru_state=state)

    # ----- 3. action tokens -----------------------------------------------------------------------
    def action_tokens(self, a_k: torch.Tensor, k: torch.Tensor | int, mode: str,
                      cond: torch.Tensor | None = None, start: int = 0) -> torch.Tensor:
        """Noisy chunk (B, n, Da) + timestep k -> action tokens (B, n, d) at the mode's grid positions.
        ``k`` may be a float tensor (continuous time); ``cond`` (B, d) is an extra embedding added to the
        timestep embedding (baselines that condition on a second time, e.g. MeanFlow's interval). ``start``: the
        rows are chunk indices start..start + n - 1."""
        B, n, _ = a_k.shape
        temb = self.time_embedding(k, B)  # (B, d)
        if cond is not None:
            temb = temb + cond
        return self.action_in(a_k) + self.grid_embedding(mode, start, start + n) + self.type_emb[2] + temb[:, None]

    def time_embedding(self, k: torch.Tensor | int, batch: int) -> torch.Tensor:
        """time_mlp(sinusoid(k)), (batch, d). Without autograd (sampling) the embedding of an integer timestep is
        kept per (k, batch) and reused while time_mlp's parameters are unchanged (same storage, same version:
        an optimiser step or a load bumps the version): DDIM visits the same few timesteps at every control
        step, and this was a twentieth of each network call at batch 1."""
        if not isinstance(k, int):
            return self.time_mlp(timestep_embedding(k, self.cfg.d_model))
        if torch.is_grad_enabled():
            return self.time_mlp(timestep_embedding(torch.full((batch,), k, dtype=torch.long), self.cfg.d_model))
        if (params := self.__dict__.get("_temb_params")) is None:  # the Parameter objects stay; a load copies into them
            params = self.__dict__["_temb_params"] = list(self.time_mlp.parameters())
        key = (k, batch, torch.is_inference_mode_enabled(), *[(p.data_ptr(), p._version) for p in params])
        cache = self.__dict__.setdefault("_temb_cache", {})
        if (temb := cache.get(key)) is None:
            if len(cache) > 256:  # stale keys of earlier parameters
                cache.clear()
            temb = cache[key] = self.time_mlp(timestep_embedding(torch.full((batch,), k, dtype=torch.long), self.cfg.d_model))
        return temb

    def _action_mask(self, n: int, n_slow: int, n_force: int) -> torch.Tensor:
        """(n, S + F + n): action p sees every slow token, force tokens <= p and actions <= p (same positions)."""
        return group_mask(n_slow, n_force, 0, n)

    def denoise(self, fctx: ForceContext, a_k: torch.Tensor, k: torch.Tensor | int, mode: str,
                cond: torch.Tensor | None = None, newest_only: bool = False) -> torch.Tensor:
        """Predict the clean chunk from noisy a_k (B, n, Da), n <= force tokens; returns (B, n, Da), or with
        ``newest_only`` the prediction of the last action alone, (B, 1, Da) (see ``_last_rows``)."""
        n = a_k.shape[1]
        if n > fctx.n_force:
            raise ValueError(f"action prefix {n} is longer than the {fctx.n_force} force tokens")
        x = self.action_tokens(a_k, k, mode, cond)
        mask = self._action_mask(n, fctx.n_slow, fctx.n_force)
        for blk, kv, last in zip(self.blocks, fctx.kv, self._last_rows(newest_only)):
            x, _ = blk(x, kv, mask, last=last)
        return self.action_out(self.ln_out(x))  # (B, n, Da) x-prediction

    def _last_rows(self, newest_only: bool) -> list[int | None]:
        """Per block, how many final rows to compute (None: all). With ``newest_only`` the last block computes only
        the newest action's row: every earlier block's output rows feed the keys and values of the next, but
        nothing reads the other rows of the last one, when the caller takes only the action due now (the
        runtime's one-call step, a DDIM's final call). The newest row is the same arithmetic, up to float
        rounding of a one-row matrix product (about 1e-7 of the action); a sixth less work at batch 1."""
        return [None] * (len(self.blocks) - 1) + [1 if newest_only else None]

    def denoise_extending(self, ctx: SlowContext, fctx: ForceContext | None, wrench_new: torch.Tensor,
                          a_k: torch.Tensor, k: torch.Tensor | int, mode: str,
                          newest_only: bool = False) -> tuple[torch.Tensor, ForceContext]:
        """``extend_force`` and ``denoise`` fused into one pass per layer (the new force tokens and the action
        tokens are one query block), for the control loop where each step appends force tokens and then
        denoises. Same result as the two calls; half the per-layer overhead at batch 1.

        With ``newest_only`` (the runtime's one-call step: it executes the newest action) the returned context also
        keeps the action tokens' K/V (``ActionCache``), and a later call on a longer prefix of the same noisy chunk
        at the same k computes only the new action rows: at a control step, one force and one action row instead
        of all n + 1. The newest action is the same arithmetic up to float rounding of smaller matrix products."""
        xf, state = self.force_encoders[mode](wrench_new, None if fctx is None else fctx.gru_state)  # (B, T, d)
        m, T, n = (0 if fctx is None else fctx.n_force), xf.shape[1], a_k.shape[1]
        if n > m + T:
            raise ValueError(f"action prefix {n} is longer than the {m + T} force tokens")
        xf = xf + self.grid_embedding(mode, m, m + T) + self.type_emb[1]
        S = ctx.kv[0].k.shape[2]
        a_key = noise_key(a_k)
        cache = fctx.actions if (newest_only and fctx is not None and isinstance(k, int)) else None
        if cache is not None and cache.k == k and cache.a_key == a_key and cache.n < n:
            return self._extend_with_actions(fctx, cache, xf, state, a_k, k, mode)
        x = torch.cat([xf, self.action_tokens(a_k, k, mode)], dim=1)  # (B, T + n, d)
        mask = group_mask(S, m, T, n)  # (T + n, S + m + T + n)
        prefix = ctx.kv if fctx is None else fctx.kv
        kvs, akv = [], []
        for blk, pkv, last in zip(self.blocks, prefix, self._last_rows(newest_only)):
            x, kv = blk(x, pkv, mask, keep_prefix=True, last=last)
            kvs.append(kv.head(S + m + T))  # the extended cache: a view of the attention's keys, no second copy
            akv.append(KV(kv.k[:, :, S + m + T:], kv.v[:, :, S + m + T:]))
        out = self.action_out(self.ln_out(x if newest_only else x[:, T:]))
        actions = ActionCache(akv, n, k, a_key, a_k.untyped_storage()) if (newest_only and isinstance(k, int)) else None
        return out, ForceContext(kv=kvs, n_slow=S, n_force=m + T, mode=mode, gru_state=state, actions=actions)

    def _extend_with_actions(self, fctx: ForceContext, cache: ActionCache, xf: torch.Tensor, state: torch.Tensor,
                             a_k: torch.Tensor, k: int, mode: str) -> tuple[torch.Tensor, ForceContext]:
        """The fused call on the new rows only: keys [slow | old force | cached actions | new force | new actions]."""
        S, m, T, a0, n = fctx.n_slow, fctx.n_force, xf.shape[1], cache.n, a_k.shape[1]
        x = torch.cat([xf, self.action_tokens(a_k[:, a0:], k, mode, start=a0)], dim=1)  # (B, T + n - a0, d)
        mask = group_mask(S, m, T, n - a0, a0)
        kvs, akv = [], []
        for blk, fkv, ckv, last in zip(self.blocks, fctx.kv, cache.kv, self._last_rows(True)):
            x, own = blk(x, fkv.cat(ckv), mask, last=last)
            kvs.append(fkv.cat(own.head(T)))
            akv.append(ckv.cat(KV(own.k[:, :, T:], own.v[:, :, T:])))
        out = self.action_out(self.ln_out(x))
        return out, ForceContext(kv=kvs, n_slow=S, n_force=m + T, mode=mode, gru_state=state,
                                 actions=ActionCache(akv, n, k, cache.a_key, cache.storage))

    # ----- training loss (paper Eq. 2-4) -----------------------------------------------------------
    def diffusion_loss(self, ctx: SlowContext, action: torch.Tensor, wrench: torch.Tensor, mode: str,
                       generator: torch.Generator | None = None) -> torch.Tensor:
        B = action.shape[0]
        eps = torch.randn(action.shape, generator=generator)
        k = torch.randint(0, self.schedule.num_steps, (B,), generator=generator)
        a_k = self.schedule.add_noise(action, eps, k)  # Eq. 1
        x0_hat = self.denoise(self.encode_force(ctx, wrench, mode), a_k, k, mode)
        eps_hat = self.schedule.eps_from_x(a_k, x0_hat, k)  # Eq. 2
        d = self.cfg.diffusion
        return weighted_eps_loss(eps_hat, eps, k, self.schedule, d.loss_weighting, d.min_snr_gamma)  # Eq. 3

    # ----- sampling -------------------------------------------------------------------------------
    @torch.no_grad()
    def sample(self, fctx: ForceContext, a_K: torch.Tensor, mode: str, steps: int,
               newest_only: bool = False) -> torch.Tensor:
        """DDIM (eta = 0) from the initial noise a_K; ``steps = 1`` is one call at k = K. ``newest_only``: return
        only the last action, (B, 1, Da), whose final call then computes only that row."""
        last = self.schedule.ddim_timesteps(steps)[-1]  # timesteps are distinct: the final call's
        return self.schedule.ddim_sample(lambda x, k: self.denoise(fctx, x, k, mode, newest_only=newest_only and k == last),
                                         a_K, steps)

    @torch.no_grad()
    def sample_extending(self, ctx: SlowContext, fctx: ForceContext | None, wrench_new: torch.Tensor,
                         a_K: torch.Tensor, mode: str, steps: int,
                         newest_only: bool = False) -> tuple[torch.Tensor, ForceContext]:
        """``sample`` after appending new force tokens; the first network call also appends them."""
        ts = self.schedule.ddim_timesteps(steps)
        x0, fctx = self.denoise_extending(ctx, fctx, wrench_new, a_K, ts[0], mode,  # 1. extend + first call
                                          newest_only=newest_only and len(ts) == 1)
        x = self.schedule.ddim_step(a_K, x0, ts[0], ts[1] if len(ts) > 1 else None)
        for i, k in enumerate(ts[1:], start=1):  # 2. the remaining DDIM steps on the extended context
            final = i + 1 == len(ts)
            x = self.schedule.ddim_step(x, self.denoise(fctx, x, k, mode, newest_only=newest_only and final), k,
                                        None if final else ts[i + 1])
        return x, fctx

    def optimizer_groups(self, weight_decay: float) -> list[dict]:
        """Decay matrices and conv kernels (p.dim() >= 2), not biases, norms or embeddings' 1-D params."""
        decay = [p for p in self.parameters() if p.requires_grad and p.dim() >= 2]
        no_decay = [p for p in self.parameters() if p.requires_grad and p.dim() < 2]
        return [{"params": decay, "weight_decay": weight_decay}, {"params": no_decay, "weight_decay": 0.0}]
