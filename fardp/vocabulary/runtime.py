"""FA-RDP's run-time threshold τ: its default, its range, and the file a calibration stores it in.

σ = 1 + exp(s) > 1 is compared with τ (mode h when σ > τ). A τ is settled once per evaluation by
``fardp.policies.runtime_config.settle_runtime``; this default is the last of its sources."""
from __future__ import annotations

import math

DEFAULT_TAU = 3.5  # the threshold when neither a flag, the run's runtime config, a calibration nor Stage 2 sets one
TAU_ABOVE = 0.0  # τ must exceed it (τ <= 1 already picks h at every slow tick, since σ > 1)
CALIBRATION_FILE = "calibration.json"  # RUN/calibration.json: `fardp calibrate --write`, read as a τ source


def tau_problem(value) -> str | None:
    """Why ``value`` is no τ (None when it is one): a finite number above :data:`TAU_ABOVE`."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f"must be a number, got {value!r}"
    if not math.isfinite(value) or value <= TAU_ABOVE:
        return f"must be a finite number > {TAU_ABOVE:g} (sigma = 1 + exp(s) is compared with it), got {value!r}"
    return None
