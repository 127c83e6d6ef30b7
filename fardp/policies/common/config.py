"""The multi-frequency visual-force Transformer's configuration (the experiment's ``model`` section, which FA-RDP
and every baseline built on the same Transformer read): network, timing on the shared 30 Hz grid, diffusion."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from fardp.timing import TimingConfig  # noqa: F401  (moved to the ground floor; re-exported for old imports)


@dataclass
class DiffusionConfig:
    num_train_steps: int = 100  # timesteps 0..99
    schedule: Literal["squaredcos_cap_v2"] = "squaredcos_cap_v2"
    ddim_steps: int = 10  # low-frequency sampler
    min_noise_std: float = 1e-3
    # Per-timestep weight of the eps-loss (Eq. 3). "eps": the paper's unweighted ||eps_hat - eps||^2, which
    # for an x-prediction network weights the x-error by SNR_k (~1600 at k = 0, 0.02 at k = 90), so the
    # high-noise timesteps where a mode is chosen get almost no gradient. "min_snr": the eps-loss times
    # min(SNR_k, gamma) / SNR_k (Min-SNR-gamma, Hang et al. 2023): the x-error weight is capped at gamma.
    # "x": the eps-loss times 1 / SNR_k, i.e. the plain x-error, the same weight at every timestep.
    loss_weighting: Literal["eps", "min_snr", "x"] = "eps"
    min_snr_gamma: float = 5.0

    def __post_init__(self):
        if self.min_snr_gamma <= 0:
            raise ValueError(f"model.diffusion.min_snr_gamma must be > 0, got {self.min_snr_gamma}")


@dataclass
class FARDPConfig:
    """The multi-frequency visual-force Transformer."""

    obs: Literal["lowdim", "images"] = "lowdim"
    d_model: int = 128
    n_layers: int = 4
    n_heads: int = 4
    ffn_mult: int = 4
    dropout: float = 0.0
    cnn_widths: tuple[int, ...] = (16, 32, 64)  # image encoder stages (GroupNorm, from scratch)
    image_token_grid: int = 3  # keep a 3x3 feature map per camera: 9 tokens, not one pooled vector
    gru_hidden: int = 64
    action_dim: int = 9  # translation (3, normalised) + 6D rotation
    timing: TimingConfig = field(default_factory=TimingConfig)
    diffusion: DiffusionConfig = field(default_factory=DiffusionConfig)
