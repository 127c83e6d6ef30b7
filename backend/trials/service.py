"""Trial ingest (API uploads, the real robot's client, eval workers) and trace reads.

An upload is validated completely before anything is written, so a bad channel in the 20th
trial of a bulk upload leaves the database untouched. The trial ``uid`` makes uploads
idempotent: a retried upload returns the stored trial instead of a duplicate.
"""
from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from sqlalchemy import func, insert, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from backend.db import check_reference, referenced_row
from backend.errors import AppError, NotFound, get_or_404
from backend.trials.codec import DTYPES, decode_array, encode_array
from backend.trials.downsample import minmax_indices
from backend.trials.models import TraceChannel, Trial
from backend.trials.schemas import TraceIn, TrialIn
from backend.config_key import row_of, tau_of, train_seed_of, trial_config_key
from fardp.records import FAILURE_CATEGORIES, LANES, OUTCOMES, SOURCES, TrialRecord
from fardp.eval.trial_rows import trial_row
from fardp.vocabulary.tasks import TASK_NAMES
from fardp.policies.registry import method_names

MAX_SAMPLES_PER_CHANNEL = 10_000_000


@dataclass
class _Channel:
    channel: str
    dtype: str
    values: np.ndarray
    t: np.ndarray | None
    t0: float
    rate_hz: float | None


def _check_choice(value, choices, field: str, optional: bool = False) -> None:
    if value is None and optional:
        return
    if value not in choices:
        raise AppError(f"{field}: {value!r} is not one of {list(choices)}", 422, field)


def validate_meta(trial: TrialIn, field: str) -> None:
    _check_choice(trial.task, TASK_NAMES, f"{field}.task")
    _check_choice(trial.method, method_names(), f"{field}.method")
    _check_choice(trial.outcome, OUTCOMES, f"{field}.outcome")
    _check_choice(trial.source, SOURCES, f"{field}.source")
    _check_choice(trial.failure_category, FAILURE_CATEGORIES, f"{field}.failure_category", optional=True)
    _check_choice(trial.lane, LANES, f"{field}.lane", optional=True)
    if trial.outcome == "success" and trial.failure_category is not None:
        raise AppError(f"{field}.failure_category: a successful trial has no failure category", 422,
                       f"{field}.failure_category")


def decode_channel(tr: TraceIn, field: str) -> _Channel:
    values = decode_array(tr.values, tr.dtype, f"{field}.values")
    if len(values) > MAX_SAMPLES_PER_CHANNEL:
        raise AppError(f"{field}.values: {len(values)} samples exceed {MAX_SAMPLES_PER_CHANNEL}", 413, f"{field}.values")
    t = None
    if tr.t is not None:
        t = decode_array(tr.t, "f8", f"{field}.t")
        if len(t) != len(values):
            raise AppError(f"{field}.t: {len(t)} timestamps for {len(values)} values (lengths must match)",
                           422, f"{field}.t")
        if len(t) > 1 and np.any(np.diff(t) < 0):
            raise AppError(f"{field}.t: timestamps must not decrease", 422, f"{field}.t")
    elif tr.rate_hz is None:
        raise AppError(f"{field}.t: give timestamps t or a sample rate rate_hz", 422, f"{field}.t")
    return _Channel(tr.channel, tr.dtype, values, t, tr.t0, tr.rate_hz)


def _decode_trial(trial: TrialIn, field: str) -> list[_Channel]:
    validate_meta(trial, field)
    seen: set[str] = set()
    channels = []
    for j, tr in enumerate(trial.traces):
        f = f"{field}.traces[{j}]"
        if tr.channel in seen:
            raise AppError(f"{f}.channel: channel {tr.channel!r} appears twice", 422, f"{f}.channel")
        seen.add(tr.channel)
        channels.append(decode_channel(tr, f))
    return channels


def _trial_row(trial: TrialIn, user_id: int | None, job_key: str | None = None,
               job_config: dict | None = None) -> Trial:
    """``job_key``/``job_config``: the config key and config of the trial's job, which a trial uploaded without a
    config takes."""
    return Trial(
        config_key=trial_config_key(trial.config, trial.info) or job_key, tau=tau_of(trial.config, trial.info), uid=trial.uid,
        row=row_of(trial.method, trial.info), train_seed=train_seed_of(trial.config or job_config, trial.info),
        experiment_id=trial.experiment_id, job_id=trial.job_id, task=trial.task,
        method=trial.method, source=trial.source, seed=trial.seed, outcome=trial.outcome,
        failure_category=trial.failure_category, lane=trial.lane, duration_s=trial.duration_s,
        abort_reason=trial.abort_reason, info=trial.info, config=trial.config,
        eff_outcome=trial.outcome, eff_failure_category=trial.failure_category, eff_lane=trial.lane,
        annotation_count=0, created_by=user_id)


def _trace_rows(trial_id: int, channels: list[_Channel]) -> list[dict]:
    rows = []
    for c in channels:
        rows.append(dict(
            trial_id=trial_id, channel=c.channel, n=len(c.values), dtype=DTYPES[c.dtype],
            values=c.values.astype(DTYPES[c.dtype], copy=False).tobytes(),
            t=None if c.t is None else c.t.astype("<f8", copy=False).tobytes(),
            t0=c.t0, rate_hz=c.rate_hz,
            vmin=float(c.values.min()) if len(c.values) else None,
            vmax=float(c.values.max()) if len(c.values) else None))
    return rows


def ingest(session: Session, trials: list[TrialIn], user_id: int | None,
           field: str = "trials") -> list[tuple[Trial, bool]]:
    """Validate every trial, then insert the new ones. Returns (trial, created) per input."""
    uids = [t.uid for t in trials]
    if len(set(uids)) != len(uids):
        dup = next(u for u in uids if uids.count(u) > 1)
        raise AppError(f"{field}: uid {dup!r} appears twice in one upload", 422, f"{field}.uid")
    decoded = []
    for i, trial in enumerate(trials):
        f = f"{field}[{i}]" if len(trials) > 1 or field == "trials" else field
        decoded.append(_decode_trial(trial, f))
        check_reference(session, Trial.experiment_id, trial.experiment_id, f"{f}.experiment_id")
        check_reference(session, Trial.job_id, trial.job_id, f"{f}.job_id")
    existing = {t.uid: t for t in session.scalars(select(Trial).where(Trial.uid.in_(uids)))}
    for i, (trial, channels) in enumerate(zip(trials, decoded)):
        if trial.uid in existing:
            f = f"{field}[{i}]" if len(trials) > 1 or field == "trials" else field
            _same_or_409(session, existing[trial.uid], trial, channels, f)
    out: list[tuple[Trial, bool]] = []
    trace_rows: list[dict] = []
    new_rows = []
    for trial, channels in zip(trials, decoded):
        if trial.uid in existing:
            out.append((existing[trial.uid], False))
            continue
        job_key = job_config = None
        if not trial.config and trial.job_id is not None:
            job = referenced_row(session, Trial.job_id, trial.job_id)  # the job's key (jobs sit above trials)
            job_key, job_config = (None, None) if job is None else (job.config_key, job.config)
        row = _trial_row(trial, user_id, job_key, job_config)
        session.add(row)
        new_rows.append((row, channels))
        out.append((row, True))
    try:
        session.flush()  # assigns trial ids
    except IntegrityError:
        # The same uid committed meanwhile by a concurrent upload (a client retrying a request that
        # is still in flight): nothing of ours was written; answer with the stored trials.
        session.rollback()
        stored = {t.uid: t for t in session.scalars(select(Trial).where(Trial.uid.in_(uids)))}
        if len(stored) != len(uids):
            raise AppError(f"{field}: a concurrent upload conflicted; retry", 409) from None
        for trial, channels in zip(trials, decoded):
            _same_or_409(session, stored[trial.uid], trial, channels, field)
        return [(stored[u], False) for u in uids]
    for row, channels in new_rows:
        trace_rows.extend(_trace_rows(row.id, channels))
    if trace_rows:
        session.execute(insert(TraceChannel), trace_rows)
    return out


META_FIELDS = ("task", "method", "outcome", "source", "seed", "failure_category", "lane", "duration_s",
               "abort_reason", "info", "config", "experiment_id", "job_id")


def differences(session: Session, stored: Trial, trial: TrialIn, channels: list[_Channel]) -> list[str]:
    """What differs between a stored trial and an upload with its uid: metadata fields by name, traces as
    ``traces.<channel>`` (missing, extra, or other samples, times, dtype or rate)."""
    diffs = [f for f in META_FIELDS if getattr(stored, f) != getattr(trial, f)]
    cols = (TraceChannel.channel, TraceChannel.dtype, TraceChannel.values, TraceChannel.t, TraceChannel.t0,
            TraceChannel.rate_hz)
    have = {r[0]: tuple(r) for r in session.execute(select(*cols).where(TraceChannel.trial_id == stored.id))}
    new = {r["channel"]: (r["channel"], r["dtype"], r["values"], r["t"], r["t0"], r["rate_hz"])
           for r in _trace_rows(stored.id, channels)}
    diffs += [f"traces.{c}" for c in sorted(set(have) | set(new)) if have.get(c) != new.get(c)]
    return diffs


def _same_or_409(session: Session, stored: Trial, trial: TrialIn, channels: list[_Channel], field: str) -> None:
    """Uploads are idempotent for the same content only: a retried upload is a no-op, but a uid that comes
    back with other content is a conflict, never silently dropped."""
    diffs = differences(session, stored, trial, channels)
    if diffs:
        raise AppError(f"{field}.uid: trial {trial.uid!r} is already stored (id {stored.id}) with other content; "
                       f"differs in: {', '.join(diffs[:20])}", 409, f"{field}.uid",
                       extra={"differs": diffs, "trial_id": stored.id})


TRIAL_SUMMARY_FIELDS = ("first_mode", "pre_contact_l_share", "sigma_pre_contact_mean", "sigma_in_contact_mean",
                        "latency_charged_median_ms", "latency_measured_median_ms")


def ingest_record(session: Session, record: TrialRecord, job_id: int | None,
                  experiment_id: int | None) -> tuple[Trial, bool]:
    """A :class:`TrialRecord` from an eval stage. The NaN policy is the robot upload queue's
    (``fardp.robot.upload.finite_channels``): a channel with a non-finite sample is left out whole and
    named in ``info.dropped_channels``, rather than failing a whole evaluation job."""
    from fardp.robot.upload import finite_channels

    record, _ = finite_channels(record)
    info = dict(record.info)
    job = referenced_row(session, Trial.job_id, job_id) if job_id is not None else None
    cell = (job.grid_cell if job is not None else None) or {}
    for key in ("row", "train_seed"):  # a campaign's eval job names the row it runs (a variant: fardp_eq3)
        if cell.get(key) is not None and key not in info:
            info[key] = cell[key]
    # the per-trial summary a committed cell keeps (first mode, σ around contact, latency medians): the claims'
    # verdicts read it from here, as they read it from a cell's JSONL
    for key, value in trial_row(record).items():
        if key in TRIAL_SUMMARY_FIELDS and value is not None and key not in info:
            info[key] = value
    traces = [TraceIn(channel=name, dtype="f8", values=_b64(tr.values), t=_b64(tr.t))
              for name, tr in record.traces.items()]
    trial = TrialIn(uid=record.uid, task=record.task, method=record.method, outcome=record.outcome,
                    source=record.source, seed=record.seed, failure_category=record.failure_category,
                    lane=record.lane, duration_s=record.duration_s, abort_reason=record.abort_reason,
                    info=info, config=record.config, experiment_id=experiment_id, job_id=job_id,
                    traces=traces)
    return ingest(session, [trial], None, field="trial")[0]


def _b64(arr: np.ndarray) -> str:
    return encode_array(arr, "f8")


def get(session: Session, trial_id: int) -> Trial:
    return get_or_404(session, Trial, trial_id, "trial")


def get_by_uid(session: Session, uid: str) -> Trial:
    trial = session.scalar(select(Trial).where(Trial.uid == uid))
    if trial is None:
        raise NotFound("trial with uid", repr(uid))
    return trial


def channels(session: Session, trial_id: int) -> list[dict]:
    rows = session.execute(
        select(TraceChannel.channel, TraceChannel.n, TraceChannel.dtype, TraceChannel.rate_hz,
               TraceChannel.vmin, TraceChannel.vmax).where(TraceChannel.trial_id == trial_id)
        .order_by(TraceChannel.channel)).all()
    return [dict(r._mapping) for r in rows]


def read_channel(session: Session, trial_id: int, channel: str, points: int | None) -> tuple[np.ndarray, np.ndarray, int]:
    """(t, values, stored length); downsampled to ``points`` unless ``points`` is None (raw)."""
    row = session.execute(
        select(TraceChannel.n, TraceChannel.dtype, TraceChannel.values, TraceChannel.t, TraceChannel.t0,
               TraceChannel.rate_hz)
        .where(TraceChannel.trial_id == trial_id, TraceChannel.channel == channel)).first()
    if row is None:
        if session.get(Trial, trial_id) is None:
            raise NotFound("trial", trial_id)
        raise NotFound(f"channel of trial {trial_id}:", repr(channel))
    n, dtype, packed, packed_t, t0, rate_hz = row  # unpack: Row.t is a Row attribute, not the column
    values = np.frombuffer(packed, dtype=dtype).astype(np.float64)
    t = np.frombuffer(packed_t, dtype="<f8") if packed_t is not None else t0 + np.arange(n) / rate_hz
    if points is not None and n > points:
        keep = minmax_indices(values, points)
        t, values = t[keep], values[keep]
    return t, values, n


def read_raw(session: Session, trial_id: int, channel: str, offset: int, limit: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Samples ``offset`` .. ``offset + limit`` of a channel, stored values as they are (t, values, stored
    length). Only those bytes are read from the database (``substr`` of the packed blobs), so a page of
    a 10M-sample channel costs a page, not the channel."""
    head = session.execute(select(TraceChannel.id, TraceChannel.n, TraceChannel.dtype, TraceChannel.t0,
                                  TraceChannel.rate_hz, TraceChannel.t.is_(None))
                           .where(TraceChannel.trial_id == trial_id, TraceChannel.channel == channel)).first()
    if head is None:
        if session.get(Trial, trial_id) is None:
            raise NotFound("trial", trial_id)
        raise NotFound(f"channel of trial {trial_id}:", repr(channel))
    row_id, n, dtype, t0, rate_hz, uniform = head
    start, stop = min(offset, n), min(offset + limit, n)
    itemsize = np.dtype(dtype).itemsize
    cols = [func.substr(TraceChannel.values, start * itemsize + 1, (stop - start) * itemsize)]
    if not uniform:
        cols.append(func.substr(TraceChannel.t, start * 8 + 1, (stop - start) * 8))
    parts = session.execute(select(*cols).where(TraceChannel.id == row_id)).first()
    values = np.frombuffer(bytes(parts[0] or b""), dtype=dtype).astype(np.float64)
    t = (np.frombuffer(bytes(parts[1] or b""), dtype="<f8") if not uniform
         else t0 + np.arange(start, stop) / rate_hz)
    return t, values, n


def channel_length(session: Session, trial_id: int, channel: str) -> int | None:
    return session.scalar(select(TraceChannel.n).where(TraceChannel.trial_id == trial_id,
                                                      TraceChannel.channel == channel))


SORTS = {"id": Trial.id, "created_at": Trial.created_at, "duration_s": Trial.duration_s, "task": Trial.task,
         "method": Trial.method, "outcome": Trial.eff_outcome}


def list_stmt(task=None, method=None, source=None, experiment_id=None, job_id=None, outcome=None,
              since=None, until=None, annotated=None, lane=None, sort="-id"):
    """``lane="none"`` selects trials that reached no contact; ``sort`` is a key of SORTS, ``-`` for
    descending (ties broken by id so that pages never overlap)."""
    key = sort.lstrip("-")
    if key not in SORTS:
        raise AppError(f"sort: {sort!r} is not one of {sorted(SORTS)} (prefix - for descending)", 422, "sort")
    col = SORTS[key]
    desc = sort.startswith("-")
    stmt = select(Trial).order_by(col.desc() if desc else col.asc(), Trial.id.desc() if desc else Trial.id.asc())
    for col, val in ((Trial.task, task), (Trial.method, method), (Trial.source, source),
                     (Trial.experiment_id, experiment_id), (Trial.job_id, job_id), (Trial.eff_outcome, outcome)):
        if val is not None:
            stmt = stmt.where(col == val)
    if lane == "none":
        stmt = stmt.where(Trial.eff_lane.is_(None))
    elif lane is not None:
        stmt = stmt.where(Trial.eff_lane == lane)
    if since is not None:
        stmt = stmt.where(Trial.created_at >= since)
    if until is not None:
        stmt = stmt.where(Trial.created_at < until)
    if annotated is True:
        stmt = stmt.where(Trial.annotation_count > 0)
    elif annotated is False:
        stmt = stmt.where(Trial.annotation_count == 0)
    return stmt


# The columns of a trial export, in order: what a row of the trial list shows, plus the ids that join it.
EXPORT_COLUMNS = ("id", "uid", "experiment_id", "job_id", "config_key", "tau", "task", "method", "source", "seed",
                  "outcome",
                  "failure_category", "lane", "eff_outcome", "eff_failure_category", "eff_lane", "duration_s",
                  "abort_reason", "annotation_count", "created_at", "info")


EXPORT_BATCH = 50  # trials read from the cursor at a time: with 60 KB of info each, about 3 MB


def check_export_size(session: Session, stmt, max_rows: int) -> None:
    """More than ``max_rows`` trials matching ``stmt`` (a :func:`list_stmt`) is a 422, before anything is sent."""
    total = session.scalar(select(func.count()).select_from(stmt.order_by(None).subquery()))
    if total > max_rows:
        raise AppError(f"format: {total} trials match, more than the {max_rows} one export holds; narrow the "
                       f"filters (e.g. experiment_id, job_id, since/until)", 422, "format")


def export_rows(session_factory, stmt) -> Iterator[dict]:
    """The rows of ``stmt`` as plain dicts, read lazily in batches of ``EXPORT_BATCH`` (``yield_per``: a
    server-side cursor on PostgreSQL) in a session of their own, which lives as long as the download."""
    from backend.trials.schemas import TrialOut

    with session_factory() as session:
        for t in session.scalars(stmt.execution_options(yield_per=EXPORT_BATCH)):
            yield TrialOut.model_validate(t).model_dump(mode="json")
            session.expunge(t)  # the identity map would otherwise keep every trial read so far
