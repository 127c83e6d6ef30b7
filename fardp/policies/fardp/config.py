"""FA-RDP configuration: network, timing on the shared 30 Hz grid, diffusion."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from fardp.interfaces import GRID_HZ


@dataclass
class TimingConfig:
    """Both modes cover the same horizon on one 30 Hz grid (paper §IV-D).

    Chunk index 0 of either mode sits at the first observation step t_s = t0 - (obs_steps - 1) / camera_hz,
    grid position = index (mode h) or stride_l * index (mode l). Force token j of a mode carries the wrench
    sample measured ``latency_steps`` mode-steps before its grid time, so at control step i the newest
    action (index now + latency_steps) only needs wrench samples up to "now".
    """

    obs_steps: int = 2  # h_o, at the camera rate (10 Hz)
    horizon_h: int = 48  # H_h at 30 Hz
    horizon_l: int = 16  # H_l at 10 Hz
    stride_l: int = 3  # grid steps per low-frequency step
    exec_h: int = 30  # h_e^h control steps per slow tick (1 s)
    exec_l: int = 10  # h_e^l
    latency_steps_h: int = 1  # l^h
    latency_steps_l: int = 1  # l^l
    force_warmup: int = 6  # wrench samples before t_s fed to the GRU (30 Hz steps) to give it context

    def __post_init__(self):
        if self.horizon_h != self.horizon_l * self.stride_l:
            raise ValueError(f"horizon_h ({self.horizon_h}) must equal horizon_l * stride_l ({self.horizon_l * self.stride_l})")
        for mode in ("h", "l"):  # the clock-driven slow loop never needs an index past the horizon
            last = self.now_index(mode) + self.exec_steps(mode) + self.latency(mode)
            if last >= self.horizon(mode):
                raise ValueError(f"mode {mode}: now index + h_e + latency steps ({last}) must stay below the horizon "
                                 f"({self.horizon(mode)})")

    def now_index(self, mode: str) -> int:
        """Chunk index of the current observation time t0 in a mode."""
        return (self.obs_steps - 1) * (1 if mode == "l" else self.stride_l)

    def horizon(self, mode: str) -> int:
        return self.horizon_h if mode == "h" else self.horizon_l

    def latency(self, mode: str) -> int:
        return self.latency_steps_h if mode == "h" else self.latency_steps_l

    def exec_steps(self, mode: str) -> int:
        return self.exec_h if mode == "h" else self.exec_l

    def exec_window_s(self, mode: str) -> float:
        """How long a chunk runs, in sim/robot time: h_e steps of the mode (1.0 s at the nominal rates)."""
        return self.exec_steps(mode) * self.stride(mode) / GRID_HZ

    def chunk_expired(self, mode: str, t_first: float, t_now: float) -> bool:
        """The slow loop's clock: a chunk whose first control step ran at ``t_first`` ends once its execution
        window has passed at ``t_now`` (half a step early, so that a loop at its nominal rate refreshes exactly
        every h_e calls). Never a count of calls: a slow sampler must not run a chunk past its horizon."""
        dt = self.stride(mode) / GRID_HZ
        return t_now - t_first >= self.exec_window_s(mode) - 0.5 * dt

    def stride(self, mode: str) -> int:
        return 1 if mode == "h" else self.stride_l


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
