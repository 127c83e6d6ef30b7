"""What a LeRobot v3.0 dataset looks like on disk, and how fardp's streams are named in it.

Layout (LeRobot's own, see docs/lerobot.md)::

    DIR/meta/info.json                                   codebase_version, fps, features, paths
    DIR/meta/stats.json                                  per-feature min/max/mean/std/count
    DIR/meta/tasks.parquet                               task string -> task_index
    DIR/meta/episodes/chunk-000/file-000.parquet         one row per episode (+ fardp's episode metadata)
    DIR/data/chunk-000/file-000.parquet                  one row per frame
    DIR/videos/<key>/chunk-000/file-000.mp4              one file per episode and camera here
    DIR/meta/fardp.json                                  fardp's dataset attributes and field names
"""
from __future__ import annotations

from fardp.data.episodes import EpisodeError

CODEBASE_VERSION = "v3.0"
# One frame clock for the whole dataset: the wrench's (and TCP pose's, and target's) 30 Hz.
FRAME_HZ = 30
CHUNKS_SIZE = 1000  # files per chunk folder (LeRobot's default)
DATA_FILES_SIZE_IN_MB = 100
VIDEO_FILES_SIZE_IN_MB = 200

INFO_PATH = "meta/info.json"
STATS_PATH = "meta/stats.json"
TASKS_PATH = "meta/tasks.parquet"
FARDP_META_PATH = "meta/fardp.json"
EPISODES_DIR = "meta/episodes"
DATA_DIR = "data"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"

# fardp stream -> LeRobot feature key. observation.state is the TCP pose and action the TCP target,
# as LeRobot's own end-effector datasets name them.
DEFAULT_KEYS: dict[str, str] = {
    "tcp_pose": "observation.state",
    "wrench": "observation.wrench",
    "lowdim": "observation.lowdim",
    "tcp_target": "action",
    "rgb_wrist": "observation.images.wrist",
    "rgb_third": "observation.images.third",
}
POSE_NAMES = ["x", "y", "z", "qw", "qx", "qy", "qz"]
FEATURE_NAMES: dict[str, list[str]] = {
    "tcp_pose": POSE_NAMES,
    "tcp_target": POSE_NAMES,
    "wrench": ["fx", "fy", "fz", "tx", "ty", "tz"],
}
# How a stream reaches the frame clock. "interpolate": linear between its two neighbouring samples
# (quaternions renormalised); used where the stream's own rate is the clock's, so it only moves each
# sample by its timing jitter. "hold": the newest sample at or before the frame (images cannot be
# interpolated, and a policy at run time also sees the newest camera frame); each 10 Hz sample then
# fills three frames, and its own time is kept in the episode row so that import restores it.
RESAMPLING: dict[str, str] = {
    "wrench": "interpolate", "tcp_pose": "interpolate", "tcp_target": "interpolate",
    "lowdim": "hold", "rgb_wrist": "hold", "rgb_third": "hold",
}
CAMERA_FIELDS = ("rgb_wrist", "rgb_third")
# A frame holds a sample stamped up to this much after the frame time: float clocks drift by ~1e-12 s
# per step, and LeRobot's own timestamp tolerance is 1e-4 s.
TIME_TOLERANCE_S = 1e-4

# LeRobot's video defaults (AV1 through SVT-AV1, 4:2:0, a keyframe every 2 frames for random access).
VIDEO_CODEC = "libsvtav1"
VIDEO_CODEC_NAME = "av1"
VIDEO_PIX_FMT = "yuv420p"
VIDEO_OPTIONS = {"g": "2", "crf": "30", "preset": "12"}

# Columns fardp adds to the episodes table (LeRobot keeps unknown columns as they are).
EPISODE_ATTRS_COLUMN = "fardp/attrs"  # the episode's attributes, JSON, exactly as in the zarr
EPISODE_NAME_COLUMN = "fardp/episode"
EPISODE_T0_COLUMN = "fardp/t0"  # episode-clock time of frame 0
SAMPLE_T_PREFIX = "fardp/sample_t/"  # + key: own timestamps of a held stream


class LeRobotFormatError(EpisodeError):
    """A LeRobot dataset cannot be written or read as asked; the message says what to change."""


def chunk_and_file(index: int) -> tuple[int, int]:
    """The (chunk_index, file_index) of the index-th file of a kind."""
    return divmod(index, CHUNKS_SIZE)


def require_extra():
    """pyarrow and PyAV, or a message that names the extra to install."""
    try:
        import av  # noqa: F401
        import pyarrow  # noqa: F401
    except ImportError as e:
        raise LeRobotFormatError(f"the LeRobot format needs the [lerobot] extra ({e.name} is missing): "
                                 "pip install -e '.[lerobot]'") from e
