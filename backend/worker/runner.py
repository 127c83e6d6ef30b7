"""Runs one attempt of a job inside a worker: claim the row, run each stage through
``fardp.pipeline.run_stage`` with hooks that write into the row, heartbeat, finish.

Every write is guarded by (job id, attempt, worker, status running): once the reaper has
requeued a job, a worker that was only presumed dead cannot overwrite the new attempt — it
sees that it lost the job and stops its stage through ``should_cancel``.
"""
from __future__ import annotations

import json
import logging
import os
import re
import shutil
import socket
import threading
import time
import traceback
from collections import deque
from pathlib import Path

from sqlalchemy import select, update
from sqlalchemy.orm import Session, sessionmaker

import backend.models  # noqa: F401  (every table, so that foreign keys resolve)
from backend.artifacts import retention
from backend.artifacts import service as artifacts
from backend.artifacts.store import ArtifactStore, CorruptObject, StoreError
from backend.db import make_engine, make_session_factory, utcnow
from backend.jobs.models import STAGE_DONE, Job, JobStage
from backend.jobs.paths import check_paths
from backend.jsonsafe import finite
from backend.artifacts import runfiles as sync
from backend.settings import Settings
from backend.trials import service as trials
from backend.worker import provenance, reuse, stopflag
from fardp import pipeline
from fardp.config import to_dict
from fardp.records import TrialRecord

log = logging.getLogger(__name__)
METRICS_HISTORY_MAX = 2000


def _jsonable(value):
    """numpy/torch scalars become floats; anything else its string (metrics must never fail a job)."""
    try:
        return float(value)
    except (TypeError, ValueError):
        return str(value)


def clean_json(value):
    """``value`` as strict JSON data: scalars as floats (or strings), non-finite numbers as null
    (``backend.jsonsafe``): a diverged stage's NaN loss must not break PostgreSQL or a browser."""
    return finite(json.loads(json.dumps(value, default=_jsonable)))


ORPHAN = re.compile(r"^\..+\.tmp(-\d+)?$")  # fardp's atomic writes: .stage1.pt.tmp-<pid>, .ckpt_5.json.tmp
STORE_TMP_MAX_AGE_S = 6 * 3600  # the artifact store's own temp copies (shared by all jobs): only old ones


def clean_orphans(workdir: Path, store_tmp: Path | None = None, now: float | None = None) -> list[Path]:
    """Temporary files a killed attempt left behind. The claim makes this attempt the only one running
    in ``workdir``, so every atomic-write temp file there is an orphan; in the store's shared temp folder
    only files older than any copy can take are."""
    removed = []
    for path in workdir.rglob(".*"):
        if path.is_file() and ORPHAN.match(path.name):
            path.unlink(missing_ok=True)
            removed.append(path)
    if store_tmp is not None and store_tmp.is_dir():
        now = time.time() if now is None else now
        for path in store_tmp.glob("*.part"):
            try:
                if now - path.stat().st_mtime > STORE_TMP_MAX_AGE_S:
                    path.unlink(missing_ok=True)
                    removed.append(path)
            except FileNotFoundError:
                pass
    return removed


def host_name(settings: Settings | None = None) -> str:
    return (settings.worker_host if settings is not None else None) or socket.gethostname()


def worker_is_gone(name: str | None, settings: Settings | None = None) -> bool:
    """True only when ``name`` (``host:pid``, see ``worker_name``) is a process of this host that has exited."""
    host, _, pid = (name or "").rpartition(":")
    if host != host_name(settings) or not pid.isdigit():
        return False  # another machine's worker: only the heartbeat timeout can tell
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        return False  # alive, someone else's
    return False


def worker_name(settings: Settings | None = None) -> str:
    return f"{host_name(settings)}:{os.getpid()}"


def leave_to_outbox(settings: Settings, job_id: int, attempt: int) -> None:
    """Mark a queued attempt as not sent, so that the outbox pass (``backend.jobs.dispatch.resend``) sends it
    again: what a worker that is shutting down does with a message it should not run."""
    engine = make_engine(settings.resolved_database_url, settings.sqlite_busy_timeout_ms)
    try:
        with make_session_factory(engine)() as s:
            s.execute(update(Job).where(Job.id == job_id, Job.attempt == attempt, Job.status == "queued")
                      .values(dispatched_at=None, updated_at=utcnow(),
                              message=f"waiting for a worker (attempt {attempt}; {worker_name(settings)} is stopping)"))
            s.commit()
    finally:
        engine.dispose()


def run_job_attempt(settings: Settings, job_id: int, attempt: int) -> str:
    engine = make_engine(settings.resolved_database_url, settings.sqlite_busy_timeout_ms)
    try:
        runner = JobRunner(make_session_factory(engine), settings, job_id, attempt)
        if not runner.claim():
            log.info("job %s attempt %s: stale or cancelled delivery, skipped", job_id, attempt)
            return "skipped"
        return runner.run()
    finally:
        engine.dispose()


class JobRunner:
    def __init__(self, session_factory: sessionmaker[Session], settings: Settings, job_id: int, attempt: int):
        self.sf = session_factory
        self.settings = settings
        self.job_id = job_id
        self.attempt = attempt
        self.worker = worker_name(settings)
        self.workdir = settings.job_workdir(job_id)  # this worker's scratch: the store holds the run
        self.store = ArtifactStore.from_settings(settings)
        self.sync = sync.RunFolderSync(self.store, job_id, self.workdir)
        self.served = settings.served_queues
        self.lock = threading.Lock()  # hooks (stage thread) vs. heartbeat thread
        self.lost = False  # the row no longer belongs to this attempt
        self.cancel = False
        self.stopping = False  # the worker is shutting down: stop the stage, requeue the job
        self.dispatcher = None  # what requeues after a stop (default: the lab's Celery app)
        self._store_failed = False  # the store failed this attempt: the scratch may hold what it lacks
        self._last_cancel_check = 0.0
        self._last_flush = 0.0
        self._dirty: dict = {}
        self._log = deque(maxlen=settings.log_tail_lines)
        self._history: list = []
        self._stages: list[str] = []
        self._stage_pos = 0

    # ---- row access -------------------------------------------------------------------------
    def _guard(self, stmt):
        return stmt.where(Job.id == self.job_id, Job.attempt == self.attempt, Job.worker == self.worker,
                          Job.status == "running")

    def _update_job(self, **values) -> bool:
        with self.sf() as s:
            res = s.execute(self._guard(update(Job)).values(updated_at=utcnow(), **values))
            s.commit()
        if res.rowcount != 1:
            self.lost = True
        return not self.lost

    def _update_stage(self, position: int, **values) -> None:
        with self.sf() as s:
            owned = s.scalar(self._guard(select(Job.id)))
            if owned is None:
                self.lost = True
                return
            s.execute(update(JobStage).where(JobStage.job_id == self.job_id, JobStage.position == position)
                      .values(**values))
            s.execute(update(Job).where(Job.id == self.job_id).values(updated_at=utcnow()))
            s.commit()

    def claim(self) -> bool:
        now = utcnow()
        with self.sf() as s:
            # a delivery on a queue this worker does not serve (a stale message after a stage's handoff) is not its
            res = s.execute(update(Job).where(Job.id == self.job_id, Job.status == "queued",
                                              Job.attempt == self.attempt, Job.cancel_requested.is_(False),
                                              Job.queue.is_(None) | Job.queue.in_(self.served))
                            .values(status="running", worker=self.worker, heartbeat_at=now, updated_at=now,
                                    workdir=str(self.workdir), message=f"running on {self.worker}"))
            if res.rowcount != 1 and not self._take_over(s, now):
                s.rollback()
                return False
            s.execute(update(Job).where(Job.id == self.job_id, Job.started_at.is_(None)).values(started_at=now))
            job = s.get(Job, self.job_id)
            self.spec = pipeline.JobSpec(task=job.task, method=job.method, preset=job.preset,
                                         overrides=list(job.overrides), stages=[st.name for st in job.stages],
                                         seed=job.seed)
            self.experiment_id = job.experiment_id
            self.config = dict(job.config or {})  # resolved at submit: what runs, also on a retry
            self._stage_done = {st.position: st.status in STAGE_DONE for st in job.stages}
            # from_job: the source's stages this job reuses, linked into its folder before the first stage runs
            source = s.get(Job, job.from_job_id) if job.from_job_id is not None else None
            self._reused = [st.name for st in job.stages if st.status == "reused"]
            self._source_workdir = Path(source.workdir) if source is not None and source.workdir else None
            self._source_id = job.from_job_id
            self._stage_queue = {st.position: st.queue for st in job.stages}
            self._stages = [st.name for st in job.stages]
            self._history = list(job.metrics_history or [])
            self._log.extend((job.log_tail or "").splitlines())
            s.commit()
        self.workdir.mkdir(parents=True, exist_ok=True)
        removed = clean_orphans(self.workdir, self.store.local_root / "tmp" if self.store.local_root else None)
        if removed:
            self.on_log(f"removed {len(removed)} temporary file(s) left by an earlier attempt: "
                        + ", ".join(p.name for p in removed[:5]))
        return True

    def _take_over(self, s: Session, now) -> bool:
        """A redelivery of the running attempt (Celery requeues a task whose pool process died) takes the job
        over at once, without waiting for the heartbeat timeout, when its worker is provably gone: a process
        of this host whose pid no longer exists. It runs as the next attempt (the count the reaper keeps)."""
        row = s.execute(select(Job.status, Job.attempt, Job.worker, Job.cancel_requested)
                        .where(Job.id == self.job_id)).first()
        if (row is None or row.status != "running" or row.attempt != self.attempt or row.cancel_requested
                or row.attempt >= self.settings.max_attempts or not worker_is_gone(row.worker, self.settings)):
            return False
        res = s.execute(update(Job).where(Job.id == self.job_id, Job.status == "running",
                                          Job.attempt == row.attempt, Job.worker == row.worker)
                        .values(worker=self.worker, attempt=row.attempt + 1, heartbeat_at=now, updated_at=now,
                                workdir=str(self.workdir),
                                message=f"running on {self.worker} (took over from {row.worker}, which is gone)"))
        if res.rowcount != 1:
            return False
        self.attempt = row.attempt + 1
        log.warning("job %s: took over from %s (gone) as attempt %s", self.job_id, row.worker, self.attempt)
        return True

    # ---- hooks --------------------------------------------------------------------------------
    def _overall(self, frac: float) -> float:
        return min(1.0, (self._stage_pos + max(0.0, min(1.0, frac))) / max(1, len(self._stages)))

    def on_progress(self, frac: float, message: str = "") -> None:
        with self.lock:
            self._dirty.update(progress=self._overall(float(frac)), message=str(message)[:2000])
            self._stage_progress = max(0.0, min(1.0, float(frac)))
        self._maybe_flush()

    def on_metrics(self, metrics: dict) -> None:
        clean = clean_json(metrics)
        with self.lock:
            self._history.append({"stage": self._stages[self._stage_pos], **clean})
            del self._history[:-METRICS_HISTORY_MAX]
            self._dirty["metrics"] = clean
            self._dirty["metrics_history"] = list(self._history)
        self._maybe_flush()

    def on_log(self, line: str) -> None:
        with self.lock:
            for part in str(line).splitlines() or [""]:
                self._log.append(part[:1000])
            self._dirty["log_tail"] = "\n".join(self._log)
        self._maybe_flush()

    def on_checkpoint(self, path: Path, meta: dict) -> None:
        """The stage has written ``path`` atomically; copy it into the store (with the run folder's other new
        files), then register it. The upload runs before the transaction, never inside it (``_upload``)."""
        self._ensure_owned()
        meta = {"stage": self._stages[self._stage_pos], **(meta or {})}
        path = Path(path)
        try:
            rel = path.resolve().relative_to(self.workdir.resolve()).as_posix()
        except ValueError:
            rel = None  # a checkpoint outside the run folder: stored on its own
        # the run folder in the store follows at once: a worker that resumes the job starts from this step
        up = self._upload(checkpoints=(rel,) if rel else ())
        stored = up.files[rel][0] if rel in up.files else self.store.put_file(path, prefix="checkpoints")
        with self.sf() as s:
            self._check_owned(s)
            row = artifacts.register(s, stored, self.job_id, self.workdir, path, meta)
            line = f"checkpoint {row.id}: {row.source_path} sha256={row.sha256[:12]}"
            self.sync.record(s, up)
            stale = retention.prune(s, self.job_id, row.stage, self.settings.keep_checkpoints)
            s.commit()
        self.sync.committed(up)
        retention.remove_files(self.store, stale)  # after the commit: no row points at a gone object
        self.on_log(line + (f" ({len(stale)} older one(s) removed, keep_checkpoints={self.settings.keep_checkpoints})"
                            if stale else ""))

    def on_trial(self, path: Path) -> None:
        self._ensure_owned()
        record = TrialRecord.load(path)
        up = self._upload()  # the record file with it: a resumed eval finds it done
        with self.sf() as s:
            self._check_owned(s)
            trials.ingest_record(s, record, self.job_id, self.experiment_id)
            self.sync.record(s, up)
            s.commit()
        self.sync.committed(up)

    def _check_owned(self, s: Session) -> None:
        """Inside a write transaction: raise (and remember) when the row no longer belongs to this attempt."""
        if s.scalar(self._guard(select(Job.id))) is None:
            self.lost = True
            raise pipeline.Cancelled()

    def _upload(self, checkpoints: tuple[str, ...] = ()) -> sync.Upload:
        """The run folder's new and changed files to the store, with no transaction open: an upload can take
        seconds to minutes (a large checkpoint, a slow link), and SQLite has one writer at a time, so a write
        lock held meanwhile would stall every other worker's and the API's writes. The rows follow in a short
        transaction (``sync.record``) that checks this attempt still owns the job; objects are content-addressed,
        so one stored by an attempt that then finds it lost the job is harmless."""
        self._ensure_owned()
        with self.sf() as s:  # a read, closed before the upload
            listed = sync.listed_paths(s, self.job_id)
        return self.sync.upload(listed, checkpoints)

    def push(self) -> None:
        """The run folder's new and changed files to the store, recorded while this attempt owns the job."""
        up = self._upload()
        with self.sf() as s:
            self._check_owned(s)
            self.sync.record(s, up)
            s.commit()
        self.sync.committed(up)

    def _ensure_owned(self) -> None:
        """A worker that lost its job (reaped while presumed dead) registers nothing more."""
        if self.lost:
            raise pipeline.Cancelled()

    def should_cancel(self) -> bool:
        now = time.monotonic()
        if now - self._last_cancel_check > 1.0:
            self._last_cancel_check = now
            self._check_row()
        return self.cancel or self.lost or self.stopping

    def should_stop(self) -> bool:
        """The cancel is this worker's graceful shutdown: the stage saves its current step, the job is requeued."""
        return self.stopping and not self.cancel and not self.lost

    def _check_row(self) -> None:
        if not self.stopping and stopflag.stop_requested(self.settings):
            self.stopping = True
        with self.sf() as s:
            row = s.execute(select(Job.cancel_requested, Job.status, Job.attempt, Job.worker)
                            .where(Job.id == self.job_id)).first()
        if row is None or row.status != "running" or row.attempt != self.attempt or row.worker != self.worker:
            self.lost = True
        elif row.cancel_requested:
            self.cancel = True

    def _maybe_flush(self, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self._last_flush < self.settings.progress_flush_s:
            return
        with self.lock:
            values, self._dirty = self._dirty, {}
            stage_progress = getattr(self, "_stage_progress", None)
        self._last_flush = now
        if values:
            self._update_job(**values)
        if stage_progress is not None:
            self._update_stage(self._stage_pos, progress=stage_progress)

    def hooks(self) -> pipeline.StageHooks:
        return pipeline.StageHooks(on_progress=self.on_progress, on_metrics=self.on_metrics, on_log=self.on_log,
                                   on_checkpoint=self.on_checkpoint, on_trial=self.on_trial,
                                   should_cancel=self.should_cancel, should_stop=self.should_stop)

    def _requeue_for_stop(self) -> str:
        """The worker is stopping: hand the job back as the next attempt, which resumes from the stage's
        last checkpoint (on this or another worker), and send it at once (the outbox pass would otherwise)."""
        self._maybe_flush(force=True)
        nxt = self.attempt + 1
        outcome = self._requeue_as(nxt, message=f"worker {self.worker} stopped; requeued as attempt {nxt}, "
                                                "resumes from its last checkpoint")
        if outcome == "requeued":
            log.info("job %s: requeued as attempt %s (worker stopping)", self.job_id, nxt)
        return outcome

    def _send(self, attempt: int) -> None:
        """Send the job to the broker now, as ``attempt`` (recorded in the outbox, which would resend it anyway)."""
        from backend.jobs.dispatch import Dispatcher, send_and_record

        with self.sf() as s:
            bind = s.get_bind()
        send_and_record(bind, self.dispatcher or Dispatcher(self.settings), self.job_id, attempt)

    def _requeue_as(self, nxt: int, **values) -> str:
        """Hand the job back as attempt ``nxt`` (its running stage pending again) and send it at once; "lost"
        when the row is no longer this attempt's (the guard), so a stale worker never requeues another's job."""
        with self.sf() as s:
            res = s.execute(self._guard(update(Job)).values(
                status="queued", attempt=nxt, worker=None, dispatched_at=None, updated_at=utcnow(), **values))
            if res.rowcount == 1:
                s.execute(update(JobStage).where(JobStage.job_id == self.job_id, JobStage.status == "running")
                          .values(status="pending"))
            s.commit()
        if res.rowcount != 1:
            return "lost"
        self._send(nxt)
        return "requeued"

    # ---- heartbeat ----------------------------------------------------------------------------
    def _heartbeat(self, stop: threading.Event) -> None:
        while not stop.wait(self.settings.heartbeat_interval_s):
            try:
                with self.sf() as s:
                    res = s.execute(self._guard(update(Job)).values(heartbeat_at=utcnow()))
                    s.commit()
                if res.rowcount != 1:
                    self.lost = True
                    return
                self._check_row()
            except Exception:  # a busy database: try again next beat
                log.exception("heartbeat failed")

    # ---- the attempt --------------------------------------------------------------------------
    def run(self) -> str:
        stop = threading.Event()
        beat = threading.Thread(target=self._heartbeat, args=(stop,), name=f"heartbeat-{self.job_id}", daemon=True)
        beat.start()
        try:
            outcome = self._run_stages()
        finally:
            stop.set()
            beat.join(timeout=5)
        if outcome in ("succeeded", "failed", "cancelled"):
            self._remove_scratch()
        return outcome

    def _remove_scratch(self) -> None:
        """The job has ended (done, failed for good, cancelled) and its run is in the store: this worker's scratch
        copy goes, or a worker's disk fills with every job it ever ran. Kept when the scratch is the run folder
        (the embedded default, no FARDP_SCRATCH_DIR) or FARDP_KEEP_SCRATCH is set. Not after "lost", "requeued"
        or "handed off": the job goes on, maybe on this machine, whose copy then spares a fetch (its pull checks
        every file's sha256 anyway)."""
        if self.settings.scratch_is_run_folder or self.settings.keep_scratch or self._store_failed:
            return  # (a store that failed the last attempt may lack the newest files: the scratch stays for a rescue)
        job_dir = self.workdir.parent  # <scratch>/jobs/<id>: the run folder ("work") and nothing of another job
        shutil.rmtree(job_dir, ignore_errors=True)
        log.info("job %s: scratch %s removed", self.job_id, job_dir)

    def _fetch_run_folder(self) -> None:
        """The scratch folder becomes the run as stored: this job's own files (an earlier attempt's, on any
        machine) and, for from_job, the source's reused stages, listed once in this job's run folder."""
        legacy = []
        if self._reused:
            with self.sf() as s:
                self._check_owned(s)
                n = 0
                if self._source_id is not None and sync.has_files(s, self._source_id):
                    n = sync.copy_stage_rows(s, self._source_id, self.job_id, self._reused)
                else:
                    legacy = list(self._reused)  # a source that ran before run folders were stored
                s.commit()
            if n:  # after the commit: a log line is a write of its own
                self.on_log(f"{', '.join(self._reused)}: reused from job {self._source_id} "
                            f"({n} file(s) from the artifact store, read-only)")
        with self.sf() as s:
            n = self.sync.pull(s, link_prefixes=tuple(f"{st}/" for st in self._reused))
        if n:
            self.on_log(f"fetched {n} file(s) of the run folder from {self.store.url}")
        for stage in legacy:
            if self._source_workdir is None or not (self._source_workdir / stage).is_dir():
                raise FileNotFoundError(f"job {self.job_id} reuses {stage} but its source job (from_job "
                                        f"{self._source_id}) has no stored run folder and its folder is gone")
            n = reuse.link_stage(self._source_workdir, self.workdir, stage)
            self.on_log(f"{stage}: reused from {self._source_workdir / stage} ({n} file(s) linked, read-only)")

    def _hand_off(self, pos: int, queue: str) -> str:
        """The next stage runs on another kind of machine: the job goes back to the broker on that stage's queue
        (Celery routes it), as the same attempt; a worker serving the queue claims it and resumes from the store."""
        self._maybe_flush(force=True)
        with self.sf() as s:
            res = s.execute(self._guard(update(Job)).values(
                status="queued", worker=None, queue=queue, dispatched_at=None, updated_at=utcnow(),
                current_stage=None, message=f"{self._stages[pos]} waits on queue {queue!r}"))
            s.commit()
        if res.rowcount != 1:
            return "lost"
        self._send(self.attempt)
        log.info("job %s: %s handed to queue %s", self.job_id, self._stages[pos], queue)
        return "handed off"

    def _requeue_for_store(self, e: StoreError) -> str:
        """The store could not be reached: this attempt fails, saying so, and the job is retried as the next
        attempt while attempts remain (nothing half-written: objects appear whole or not at all, and the rows of
        a push that failed were never committed)."""
        self._store_failed = True
        nxt = self.attempt + 1
        what = f"{type(e).__name__}: {e}"[:1500]
        self.on_log(f"attempt {self.attempt} failed on {self.worker}: {what}")  # the log keeps it past the next claim
        self._maybe_flush(force=True)
        if nxt > self.settings.max_attempts:
            self._update_stage(self._stage_pos, status="failed", finished_at=utcnow())
            self._update_job(status="failed", finished_at=utcnow(), message=f"attempt {self.attempt}: {what}",
                             error=traceback.format_exc()[-8000:])
            return "failed"
        return self._requeue_as(nxt, error=traceback.format_exc()[-8000:],
                                message=f"attempt {self.attempt} failed on {self.worker}: {what}; "
                                        f"retried as attempt {nxt}")

    def _run_stages(self) -> str:
        hooks = self.hooks()
        try:
            # once per job, from the config stored at submit (a preset edited since does not change it)
            self._fetch_run_folder()
            cfg = pipeline.resolve_run_config(self.spec, self.workdir, self.config)
            # the submit check again, under this worker's settings: a job queued before a folder was delisted
            # (or written to the database by hand) reads no path the lab does not allow
            check_paths(to_dict(cfg), [], self.settings)
            self.push()  # config.yaml
            for pos, stage in enumerate(self._stages):
                self._stage_pos = pos
                self._stage_progress = None
                if self._stage_done.get(pos):
                    continue
                queue = self._stage_queue.get(pos)
                if queue and queue not in self.served:
                    return self._hand_off(pos, queue)
                hooks.check_cancel()
                self._update_job(current_stage=stage, progress=self._overall(0.0), message=f"{stage}: started")
                self._update_stage(pos, status="running", started_at=utcnow(), progress=0.0, host=self.worker)
                result = pipeline.run_stage(stage, self.spec, self.workdir, hooks, cfg)
                self.push()  # the stage's files and DONE.json
                self._maybe_flush(force=True)
                with self.lock:  # the stage is done: no later flush may write its last reported fraction back
                    self._stage_progress = None
                skipped = bool((result or {}).get("skipped"))
                # the lineage (backend.lineage) reads the commit and the demos hash from here
                result = {**(result or {}), "provenance": provenance.for_stage(stage, self.workdir)}
                # a stage with nothing to do for this method (stage 2 of a baseline) is shown as skipped
                self._update_stage(pos, status="skipped" if skipped else "succeeded",
                                   progress=1.0, finished_at=utcnow(), result=clean_json(result))
            self._maybe_flush(force=True)
            self._update_job(status="succeeded", progress=1.0, finished_at=utcnow(), current_stage=None,
                             message="succeeded")
            return "succeeded"
        except pipeline.Cancelled:
            if self.lost:
                return "lost"
            if self.stopping and not self.cancel:
                return self._requeue_for_stop()
            self._maybe_flush(force=True)
            self._update_stage(self._stage_pos, status="cancelled", finished_at=utcnow())
            self._update_job(status="cancelled", finished_at=utcnow(), message="cancelled")
            return "cancelled"
        except StoreError as e:
            if self.lost:
                return "lost"
            if isinstance(e, CorruptObject):  # another attempt would read the same bytes: fail, naming the object
                return self._fail(e)
            log.warning("job %s: artifact store: %s", self.job_id, e)
            return self._requeue_for_store(e)
        except Exception as e:
            if self.lost:
                return "lost"
            log.exception("job %s failed", self.job_id)
            return self._fail(e)

    def _fail(self, e: Exception) -> str:
        self._maybe_flush(force=True)
        self._update_stage(self._stage_pos, status="failed", finished_at=utcnow())
        self._update_job(status="failed", finished_at=utcnow(), message=f"{type(e).__name__}: {e}"[:2000],
                         error=traceback.format_exc()[-8000:])
        return "failed"
