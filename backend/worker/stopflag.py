"""A graceful stop reaches the running stage: Celery's warm shutdown (SIGTERM to the worker's main process)
fires ``worker_shutting_down`` in the main process, which drops a flag file named after its host and pid;
the job runner (in the pool child, or in the main process itself with ``--pool=solo``) looks for the flag
of its own and its parent's pid each time it checks its cancel flag (about once a second), stops its stage
at the stage's next cancel check with ``fardp.pipeline.Stopping`` (a training loop saves a checkpoint at its
current step first), and requeues the job as a new attempt that resumes from that checkpoint
(``JobRunner._requeue_for_stop``)."""
from __future__ import annotations

import os
import socket
from pathlib import Path


def _dir(settings) -> Path:
    return Path(settings.resolved_artifact_root) / ".worker-stop"


def flag_path(settings, pid: int) -> Path:
    return _dir(settings) / f"{socket.gethostname()}-{pid}"


def request_stop(settings, pid: int | None = None) -> Path:
    path = flag_path(settings, os.getpid() if pid is None else pid)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.touch()
    return path


def clear(settings, pid: int | None = None) -> None:
    flag_path(settings, os.getpid() if pid is None else pid).unlink(missing_ok=True)


def stop_requested(settings) -> bool:
    return any(flag_path(settings, pid).exists() for pid in {os.getpid(), os.getppid()})
