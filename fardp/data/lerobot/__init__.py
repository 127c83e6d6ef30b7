"""LeRobot dataset format (codebase version v3.0), both ways: export a fardp episode dataset to a local
LeRobot dataset, import a local LeRobot dataset into the fardp episode format.

Written with pyarrow (parquet) and PyAV (video), the ``[lerobot]`` extra. The standalone
``lerobot-dataset`` package cannot be imported beside the CPU build of torch 2.13 (its torchvision and
torchcodec wheels are CUDA builds); see docs/lerobot.md. Local folders only: nothing here talks to a hub.

    from fardp.data.lerobot import export_lerobot, import_lerobot
    export_lerobot("data/button.zarr", "data/button-lerobot")
    import_lerobot("data/button-lerobot", "data/button-again.zarr")
"""
from __future__ import annotations

from fardp.data.lerobot.layout import DEFAULT_KEYS, FRAME_HZ, LeRobotFormatError
from fardp.data.lerobot.reader import import_lerobot
from fardp.data.lerobot.writer import export_lerobot

__all__ = ["export_lerobot", "import_lerobot", "DEFAULT_KEYS", "FRAME_HZ", "LeRobotFormatError"]
