"""Contact sheets: an episode of the scripted demonstrator seen from both cameras, as one PNG.

Rows are the cameras (wrist on top, third view below), columns are evenly spaced instants of the episode.
The PNG encoder is a few lines of zlib, so rendering needs nothing beyond numpy and MuJoCo.
"""
from __future__ import annotations

import struct
import zlib
from dataclasses import replace
from pathlib import Path

import numpy as np

from fardp.sim.config import SimConfig

GAP = 4  # px between tiles
BACKGROUND = 255


def write_png(path: str | Path, image: np.ndarray) -> Path:
    """Write an (H, W, 3) uint8 image as an 8-bit RGB PNG."""
    img = np.ascontiguousarray(image, dtype=np.uint8)
    if img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"expected an (H, W, 3) image, got {img.shape}")
    h, w, _ = img.shape
    raw = b"".join(b"\x00" + img[y].tobytes() for y in range(h))  # filter type 0 per scanline

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b"")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(png)
    return path


def contact_sheet(rows: list[list[np.ndarray]]) -> np.ndarray:
    """Tile equally sized frames: rows x columns with a white gap."""
    h, w, _ = rows[0][0].shape
    n_rows, n_cols = len(rows), max(len(r) for r in rows)
    sheet = np.full((n_rows * h + (n_rows + 1) * GAP, n_cols * w + (n_cols + 1) * GAP, 3), BACKGROUND, np.uint8)
    for i, row in enumerate(rows):
        for j, frame in enumerate(row):
            y, x = GAP + i * (h + GAP), GAP + j * (w + GAP)
            sheet[y:y + h, x:x + w] = frame
    return sheet


def render_episode(task: str, seed: int, out: str | Path, *, frames: int = 8, size: int = 160,
                   lane: str | None = None, sim: SimConfig | None = None) -> dict:
    """Run the demonstrator on ``task``/``seed`` with cameras on and write a contact sheet PNG."""
    from fardp.recorder import MultiRateRecorder
    from fardp.sim.rollout import rollout
    from fardp.sim.demonstrator import ScriptedDemonstrator
    from fardp.sim.env import make_env

    if frames < 1:
        raise ValueError("frames must be at least 1")
    cfg = replace(sim or SimConfig(), cameras=True, image_size=size, end_on_success=False)
    env = make_env(task, cfg)
    try:
        rec = MultiRateRecorder()
        trial = rollout(ScriptedDemonstrator(env, lane=lane, seed=seed), env, latency=0.0, seed=seed, recorder=rec)
    finally:
        env.close()
    streams = rec.streams()
    n = len(streams["rgb_wrist"][0])
    pick = np.unique(np.linspace(0, n - 1, frames).round().astype(int))
    rows = [[streams[s][1][i] for i in pick] for s in ("rgb_wrist", "rgb_third")]
    path = write_png(out, contact_sheet(rows))
    return {"path": str(path), "task": env.task.name, "seed": seed, "lane": trial.lane, "outcome": trial.outcome,
            "times": [round(float(streams["rgb_wrist"][0][i]), 2) for i in pick]}
