"""Encoding a LeRobot video must not leave the process, or anything it starts later, real-time.

As root, SVT-AV1 makes its encoder threads and its caller SCHED_FIFO 99; children inherit that, and a busy
FIFO thread starves the rest of its core (a pinned CI run's `fardp demos` pool never finished). Each check
runs in a fresh interpreter because the codec decides once per process whether it may raise priority.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import threading

import pytest

PROBE = r"""
import json, os, subprocess, sys
from pathlib import Path
import numpy as np
from fardp.data.lerobot.video import encode_video, decode_video

frames = np.random.default_rng(0).integers(0, 255, (6, 32, 32, 3), dtype=np.uint8)
out = Path(sys.argv[1]) / "cam.mp4"
encode_video(frames, out, fps=10)
policies = {}
for task in Path(f"/proc/{os.getpid()}/task").iterdir():
    fields = (task / "stat").read_text().rsplit(")", 1)[1].split()
    policies[task.name] = int(fields[38])  # field 41 of stat: the thread's scheduling policy
child = subprocess.run([sys.executable, "-c", "import os; print(os.sched_getscheduler(0))"],
                       capture_output=True, text=True, check=True)
print(json.dumps({"caller": os.sched_getscheduler(0), "threads": policies, "child": int(child.stdout),
                  "frames": len(decode_video(out, 0.0, 6, 10))}))
"""


def _can_raise_priority() -> bool:
    """Whether this process may make a thread SCHED_FIFO (root or CAP_SYS_NICE); tried on a throwaway thread."""
    ok = []

    def attempt():
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
            ok.append(True)
        except (PermissionError, OSError, AttributeError):
            pass

    t = threading.Thread(target=attempt)
    t.start()
    t.join()
    return bool(ok)


def _probe(tmp_path) -> dict:
    env = dict(os.environ, SVT_LOG="1")
    proc = subprocess.run([sys.executable, "-c", PROBE, str(tmp_path)], capture_output=True, text=True,
                          env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.skipif(not hasattr(os, "sched_getscheduler"), reason="no POSIX scheduling interface")
def test_encoding_a_video_leaves_every_thread_and_later_child_at_normal_priority(tmp_path):
    if not _can_raise_priority():
        pytest.skip("this process cannot raise thread priority (not root, no CAP_SYS_NICE), so SVT-AV1 cannot either")
    seen = _probe(tmp_path)
    assert seen["frames"] == 6
    assert seen["caller"] == os.SCHED_OTHER, "the encoding thread's caller was left real-time"
    assert set(seen["threads"].values()) <= {os.SCHED_OTHER, os.SCHED_BATCH, os.SCHED_IDLE}, seen["threads"]
    assert seen["child"] == os.SCHED_OTHER, "a process started after the export inherited a real-time policy"
