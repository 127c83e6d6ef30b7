"""Helpers shared by the dashboard and viewer tests: a live lab (API + pages) on SQLite with a
few trials that look like FA-RDP rollouts, and a headless Debian chromium."""
from __future__ import annotations

import base64
import shutil
import sys
import uuid
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
BACKEND_TESTS = HERE.parent / "backend"
if str(BACKEND_TESTS) not in sys.path:
    sys.path.insert(0, str(BACKEND_TESTS))  # reuse the service tests' Lab, LiveServer, workers

# The last three keep background tabs animating: a test drives two viewer clients in two tabs, and a throttled
# tab gets no animation frames, so Playwright's actionability checks on it wait forever.
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run", "--disable-background-timer-throttling",
                 "--disable-backgrounding-occluded-windows", "--disable-renderer-backgrounding"]
NO_CHROMIUM = "Debian chromium is not installed (apt-get install -y chromium; ./lab installs it)"
LAYOUT = {"start": [-0.3, 0.0, 0.05], "object_pos": [0.05, 0.0, 0.06], "contact": [0.04, 0.0, 0.06],
          "front_block_right": [-0.1, -0.075, 0.06], "center_post": [-0.1, 0.0, 0.06],
          "front_block_left": [-0.1, 0.075, 0.06]}


def chromium_path() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def _b64(a) -> str:
    return base64.b64encode(np.asarray(a, dtype="<f8").tobytes()).decode()


def rollout_channels(seed: int = 0, n: int = 240, lane_y: float = 0.04) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """A 30 Hz trial: the TCP threads a lane, touches the object at ~60% of the way, the force and σ
    rise after contact, and the policy switches from mode l to h shortly before (policy calls at
    10 Hz in mode l, 30 Hz in mode h, as the runtime does)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 30.0
    s = np.linspace(0, 1, n)
    contact = s > 0.6
    x = np.interp(s, [0, 0.6, 1], [-0.3, 0.04, 0.05])
    y = np.interp(s, [0, 0.25, 0.45, 0.6, 1], [0, lane_y, lane_y, 0, 0])
    z = np.full(n, 0.05) + 0.01 * np.sin(6 * s)
    fx = np.where(contact, 6 + 2 * np.sin(20 * s), 0) + 0.05 * rng.normal(size=n)
    ch = {"tcp_x": (t, x), "tcp_y": (t, y), "tcp_z": (t, z), "fx": (t, -fx), "fy": (t, 0.1 * fx),
          "fz": (t, 0.3 * fx), "contact": (t, contact.astype(float))}
    # the object channels of a sim trial: it gives way at 80% of the trial, the load stays under its rating
    ch.update({"event": (t, (s > 0.8).astype(float)), "load": (t, np.abs(fx)), "load_limit": (t, np.full(n, 9.0))})
    # σ rises as the tool closes in on the object (the last ~10% of the approach) and stays high
    switch = int(0.5 * n)
    call_t = np.concatenate([t[:switch][::3], t[switch:]])
    sigma = np.where(call_t >= t[switch], 6.0, 1.0) + 0.2 * rng.normal(size=len(call_t))
    ch["sigma"] = (call_t, sigma)
    ch["mode"] = (call_t, (sigma > 3.5).astype(float))
    return ch


def trial_payload(method="fardp", task="dual_button_press", source="sim", outcome="success", lane="left",
                  seed=0, **kw) -> dict:
    ch = rollout_channels(seed)
    d = {"uid": uuid.uuid4().hex, "task": task, "method": method, "source": source, "outcome": outcome,
         "lane": lane, "seed": seed, "duration_s": 8.0,
         "info": {"layout": LAYOUT}, "config": {"stage2": {"tau": 3.5}},
         "traces": [{"channel": c, "dtype": "f8", "values": _b64(v), "t": _b64(tt)} for c, (tt, v) in ch.items()]}
    if outcome == "failure":
        d["failure_category"] = "lost_contact"
    d.update(kw)
    return d


PAPER_METHODS = ("dp", "rdp", "implicit_rdp", "regression", "fardp", "hf_distilled", "hf_alone", "meanflow",
                 "consistency")


def register_paper_methods() -> list[str]:
    """Let this process's API accept the paper's baseline names (the baselines branch registers the
    real ones); returns the names added, for :func:`unregister`."""
    from fardp.policies.registry import METHODS

    added = [m for m in PAPER_METHODS if m not in METHODS]
    for m in added:
        METHODS[m] = ("fardp.policies.common.config:FARDPConfig", "fardp.policies.fardp.model:FARDPModel")
    return added


def unregister(names: list[str]) -> None:
    from fardp.policies.registry import METHODS

    for m in names:
        METHODS.pop(m, None)
