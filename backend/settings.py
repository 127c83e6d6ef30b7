"""Service settings from the environment (``FARDP_*``), one object shared by API, worker and CLI.

Defaults give the embedded single-machine lab: everything under one data directory
(``FARDP_DATA_DIR``, default ``./.lab``) — a SQLite database, kombu's ``sqla+sqlite`` broker and the
artifact store. Setting ``FARDP_DATABASE_URL`` / ``FARDP_BROKER_URL`` switches to PostgreSQL / Redis.
"""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import re

from pydantic_settings import BaseSettings, SettingsConfigDict
from pydantic import Field, field_validator

from fardp.vocabulary.stages import STAGE_ORDER

QUEUE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.:-]{0,99}$")  # a Celery queue's name, here and in a job


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="FARDP_", extra="ignore")

    data_dir: Path = Path(".lab")
    database_url: str | None = None  # default: sqlite:///<data_dir>/lab.sqlite
    broker_url: str | None = None  # default: sqla+sqlite:///<data_dir>/broker.sqlite
    artifact_root: Path | None = None  # default: <data_dir>/artifacts
    # The artifact store (backend.artifacts.store): a folder (file:///path or a plain path; default: the artifact
    # root, as on one machine), a shared file system's folder, or s3://bucket/prefix on any S3-compatible store
    # (MinIO, Ceph RGW, AWS) with artifact_endpoint_url for a store other than AWS
    artifact_url: str | None = None
    artifact_endpoint_url: str | None = None  # e.g. http://minio:9000; keys from AWS_ACCESS_KEY_ID/..._SECRET_...
    artifact_timeout_s: float = 10.0  # connect/read timeout of one store request (a store that is down fails fast)
    # Where a worker runs its jobs (its own disk). Default: <artifact root>/jobs/<id>/work, as on one machine
    scratch_dir: Path | None = None
    # keep a job's scratch folder after the job ends (for debugging on the worker): by default a worker with a scratch
    # folder of its own removes it once the job is done, failed or cancelled, everything being in the store
    keep_scratch: bool = False
    worker_host: str | None = None  # the host name a worker records (default: socket.gethostname())
    # the queues the worker serves (fardp-lab worker --queues sets it), comma-separated; default: FARDP_QUEUE
    worker_queues: str | None = None
    # stage -> queue ("stage1=gpu,stage2=gpu,stage3=gpu"): a stage not named goes to the job's queue
    stage_queues: str = ""

    api_host: str = "127.0.0.1"
    api_port: int = 8765
    viewer_port: int = 8766
    viewer_host: str = "127.0.0.1"  # the viewer's bind address (docker-compose sets 0.0.0.0 inside its container)
    viewer_secret: str | None = None  # signs viewer tickets; default: <artifact root>/.viewer-secret
    viewer_ticket_ttl_s: float = 120.0  # a ticket is good for connecting this long after it was issued
    session_ttl_s: float = 7 * 24 * 3600.0  # the dashboard's session cookie (backend.auth.session); renewed per page

    max_request_bytes: int = 64 * 1024 * 1024  # larger bodies get 413
    page_size_max: int = 500
    max_raw_points: int = 1_000_000  # samples one raw trace read returns at most (page beyond: offset, limit)
    sqlite_busy_timeout_ms: int = 30_000
    # Downloads (CSV/JSON exports) and /events streams running at once in one API process: beyond, a 429.
    export_max_per_user: int = Field(2, ge=1)
    export_max_concurrent: int = Field(4, ge=1)
    events_max_per_user: int = Field(10, ge=1)
    events_max_concurrent: int = Field(100, ge=1)
    events_db_threads: int = Field(4, ge=1)  # threads the open /events streams share for their database reads

    @field_validator("stage_queues")
    @classmethod
    def _stage_queues(cls, value: str) -> str:
        """A lab-wide stage map that routes nothing as meant must stop the service at start, naming the setting:
        a misspelt stage ("stage_1=gpu") would silently send that stage to the job's queue, a CPU worker's."""
        for part in (p.strip() for p in value.split(",")):
            if not part:
                continue
            stage, eq, queue = (x.strip() for x in part.partition("="))
            if not eq or stage not in STAGE_ORDER or not QUEUE_NAME.match(queue):
                raise ValueError(f"FARDP_STAGE_QUEUES: {part!r} is not STAGE=QUEUE with STAGE one of "
                                 f"{', '.join(STAGE_ORDER)} and QUEUE a queue name (letters, digits, _ . : -)")
        return value

    # Folders (os.pathsep-separated) whose .yaml files may be named as a job's preset, besides configs/.
    preset_dirs: str = ""
    # Folders (os.pathsep-separated) a job may read datasets and other named files from (demos.dataset,
    # eval.latency_profile), besides the data directory and the artifact store (backend.jobs.paths).
    dataset_dirs: str = ""

    queue: str = "fardp"  # the Celery queue jobs go to (one lab per queue on a shared broker)

    # Job machinery. A stage may run for hours on a GPU: Redis must not redeliver a task that
    # is still running, so its visibility timeout is far above the longest stage.
    heartbeat_interval_s: float = 5.0
    heartbeat_timeout_s: float = 60.0  # a running job with an older heartbeat belongs to a dead worker
    reaper_interval_s: float = 15.0
    max_attempts: int = 3  # deliveries of one job before the reaper marks it lost
    dispatch_retry_s: float = 10.0  # a queued job the broker did not take is sent again after this
    resend_unclaimed_s: float = 900.0  # ... and one that no worker claimed for this long, too
    visibility_timeout_s: int = 48 * 3600
    worker_max_tasks_per_child: int = 1  # a fresh process per job frees GPU memory
    progress_flush_s: float = 0.5  # throttle of progress/metrics/log writes to the job row
    log_tail_lines: int = 200
    # checkpoint retention in the store: the newest N of each stage of a job (default 2: the final one and the
    # last before it); older periodic copies are deleted as new ones arrive. 0 keeps every one
    keep_checkpoints: int = Field(2, ge=0)
    stop_grace_s: float = 15.0  # fardp-lab up: how long children get after SIGTERM before SIGKILL
    events_poll_s: float = 0.5
    events_auth_recheck_s: float = 2.0  # an open /events stream re-checks its token this often
    events_max_s: float = 3600.0  # a stream closes after this long; EventSource resumes it (Last-Event-ID)

    @property
    def resolved_data_dir(self) -> Path:
        return self.data_dir.expanduser().resolve()

    @property
    def resolved_database_url(self) -> str:
        return self.database_url or f"sqlite:///{self.resolved_data_dir / 'lab.sqlite'}"

    @property
    def resolved_broker_url(self) -> str:
        return self.broker_url or f"sqla+sqlite:///{self.resolved_data_dir / 'broker.sqlite'}"

    @property
    def resolved_artifact_root(self) -> Path:
        return (self.artifact_root or self.resolved_data_dir / "artifacts").expanduser().resolve()

    @property
    def resolved_artifact_url(self) -> str:
        return self.artifact_url or self.resolved_artifact_root.as_uri()

    @property
    def scratch_is_run_folder(self) -> bool:
        """No scratch folder of its own: the job runs in the run folder under the artifact root (the embedded
        default), which stays after the job."""
        return self.scratch_dir is None

    def job_workdir(self, job_id: int) -> Path:
        """The run folder a worker of this machine runs ``job_id`` in (its scratch)."""
        if self.scratch_is_run_folder:
            return self.resolved_artifact_root / "jobs" / str(job_id) / "work"
        return self.scratch_dir.expanduser().resolve() / "jobs" / str(job_id) / "work"

    @property
    def served_queues(self) -> list[str]:
        names = [q.strip() for q in (self.worker_queues or "").split(",") if q.strip()]
        return names or [self.queue]

    @property
    def stage_queue_map(self) -> dict[str, str]:
        pairs = [p.split("=", 1) for p in self.stage_queues.split(",") if "=" in p]
        return {k.strip(): v.strip() for k, v in pairs if k.strip() and v.strip()}


@lru_cache
def get_settings() -> Settings:
    return Settings()
