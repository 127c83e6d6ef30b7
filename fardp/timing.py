"""The timing of both modes on the shared 30 Hz grid (paper §IV-D): a ground-floor contract, since the window
sampler (fardp.data), the policies' runtimes and the evaluation all index chunks by it."""
from __future__ import annotations

from dataclasses import dataclass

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
