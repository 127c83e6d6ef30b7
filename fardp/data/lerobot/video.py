"""Camera streams as video files through PyAV, with LeRobot's encoder settings."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from fardp.data.lerobot.layout import (TIME_TOLERANCE_S, VIDEO_CODEC, VIDEO_CODEC_NAME, VIDEO_OPTIONS,
                                       VIDEO_PIX_FMT, LeRobotFormatError)
from fardp.data.lerobot.no_realtime import call_without_realtime_priority


def encode_video(frames: np.ndarray, path: Path, fps: int) -> None:
    """(K, H, W, 3) uint8 frames, one per frame of the clock, to an mp4 at ``fps``. The encoder runs where it
    cannot make threads real-time (SVT-AV1 does as root; see ``no_realtime``)."""
    call_without_realtime_priority(_encode_video, frames, path, fps)


def _encode_video(frames: np.ndarray, path: Path, fps: int) -> None:
    import av

    # SVT-AV1 prints its configuration banner to stderr for every file unless told otherwise.
    os.environ.setdefault("SVT_LOG", "1")
    path.parent.mkdir(parents=True, exist_ok=True)
    h, w = frames.shape[1:3]
    with av.open(str(path), "w") as out:
        stream = out.add_stream(VIDEO_CODEC, fps, options=dict(VIDEO_OPTIONS))
        stream.pix_fmt, stream.width, stream.height = VIDEO_PIX_FMT, w, h
        for img in frames:
            for packet in stream.encode(av.VideoFrame.from_ndarray(np.ascontiguousarray(img), format="rgb24")):
                out.mux(packet)
        for packet in stream.encode():
            out.mux(packet)


def video_info(height: int, width: int, fps: int) -> dict:
    """The ``info`` block LeRobot keeps with a video feature in info.json."""
    return {"video.height": height, "video.width": width, "video.codec": VIDEO_CODEC_NAME,
            "video.pix_fmt": VIDEO_PIX_FMT, "video.is_depth_map": False, "video.fps": fps,
            "video.channels": 3, "has_audio": False}


def decode_video(path: Path, from_s: float, n_frames: int, fps: float) -> np.ndarray:
    """The ``n_frames`` frames of an episode that starts ``from_s`` seconds into the file, (K, H, W, 3) u8.
    Frames are matched to the clock by their presentation time, so files holding several episodes work."""
    import av

    if not path.exists():
        raise LeRobotFormatError(f"video {path} is missing")
    out: list[np.ndarray | None] = [None] * n_frames
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        if from_s > 0:
            container.seek(int(from_s / stream.time_base), stream=stream, backward=True, any_frame=False)
        for frame in container.decode(stream):
            t = float(frame.pts * stream.time_base) if frame.pts is not None else float(frame.time)
            k = int(round((t - from_s) * fps))
            if abs(t - from_s - k / fps) > max(TIME_TOLERANCE_S, 0.25 / fps) or k < 0:
                continue
            if k >= n_frames:
                break
            out[k] = frame.to_ndarray(format="rgb24")
    missing = [k for k, f in enumerate(out) if f is None]
    if missing:
        raise LeRobotFormatError(f"video {path}: {len(missing)} of {n_frames} frames missing from {from_s:.3f} s "
                                 f"(first missing frame {missing[0]})")
    return np.stack(out)


__all__ = ["encode_video", "decode_video", "video_info"]
