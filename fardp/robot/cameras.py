"""Cameras through OpenCV capture devices, each read by its own thread so a slow USB camera never
blocks the command loop. Frames are stamped with :func:`fardp.robot.base.now` when they arrive and
resized to the size the policy was trained on."""
from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from fardp.robot.base import Frame, RobotError, now


@dataclass
class CameraConfig:
    name: str  # stream name: "rgb_wrist" or "rgb_third"
    device: int | str  # OpenCV device index or URL
    size: int = 96  # square output size (the training image size)


def _cv2():
    try:
        import cv2
    except ImportError as e:
        raise RobotError("cameras need OpenCV: pip install 'fardp[robot]' (opencv-python-headless)") from e
    return cv2


class OpenCVCamera:
    def __init__(self, cfg: CameraConfig):
        self.cfg = cfg
        self.latest: Frame | None = None
        self._cap = None
        self._thread: threading.Thread | None = None
        self._running = False

    def start(self) -> None:
        cv2 = _cv2()
        self._cap = cv2.VideoCapture(self.cfg.device)
        if not self._cap.isOpened():
            raise RobotError(f"camera {self.cfg.name}: cannot open device {self.cfg.device!r}")
        self._running = True
        self._thread = threading.Thread(target=self._loop, name=f"camera-{self.cfg.name}", daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        cv2 = _cv2()
        while self._running:
            ok, bgr = self._cap.read()  # blocks until the next frame
            t = now()
            if not ok:
                continue  # the watchdog notices a camera that stopped delivering
            img = cv2.resize(bgr, (self.cfg.size, self.cfg.size), interpolation=cv2.INTER_AREA)
            self.latest = Frame(t, np.ascontiguousarray(img[:, :, ::-1]))  # BGR -> RGB

    def stop(self) -> None:
        self._running = False
        if self._thread is not None:
            self._thread.join(1.0)
        if self._cap is not None:
            self._cap.release()
