"""A job's run folder kept in the artifact store, so that any worker resumes any job (several machines:
docs/service/deploy.md).

A worker runs a job in a folder on its own disk (its scratch). Whenever the stage has written something a later
attempt needs (a checkpoint, a trial record, a stage's ``DONE.json`` and files, the run's ``config.yaml``) the
worker pushes the folder: each new or changed file goes to the store as a content-addressed object (all of them in
one batch, with no database transaction open: an upload may be slow, and SQLite has one writer at a time), then
its row in ``run_files`` (path -> key, sha256) is updated in a short transaction that checks the worker still owns
the job.
A worker that claims the job later (a retry, a takeover after a SIGKILL, another machine) pulls it: the scratch
folder becomes what the store holds (missing or changed files fetched and checked against their sha256, files
the store does not list removed), so the stage resumes from the last stored checkpoint, exactly where any other
worker would.

``from_job`` copies the source's rows of the reused stages (the objects are content-addressed: nothing is
copied in the store); the pull then fetches them, or links them read-only to the store's own files when the
store is a local folder. Nothing ever links into another worker's scratch.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from sqlalchemy import delete, select
from sqlalchemy.orm import Session

from backend.artifacts.store import ArtifactStore, sha256_of
from backend.db import utcnow
from backend.artifacts.models import RunFile

# what atomic writes leave while they run (fardp's .x.tmp-<pid>, this module's .x.fetch-<id>.tmp): never pushed
TEMP = re.compile(r"^\..+\.tmp(-\d+)?$|\.part$")


@dataclass
class Upload:
    """Files stored by :meth:`RunFolderSync.upload`, to be listed by :meth:`RunFolderSync.record`."""
    files: dict[str, tuple[tuple[str, str, int], tuple[int, int]]]  # path -> ((key, sha256, size), (size, mtime))
    keep: set[str]  # every path the folder has now (files and from_job links): the others leave the list


def listed_paths(session: Session, job_id: int) -> set[str]:
    return set(session.scalars(select(RunFile.path).where(RunFile.job_id == job_id)))


def rows(session: Session, job_id: int) -> list[RunFile]:
    return list(session.scalars(select(RunFile).where(RunFile.job_id == job_id).order_by(RunFile.path)))


def has_files(session: Session, job_id: int) -> bool:
    return session.scalar(select(RunFile.id).where(RunFile.job_id == job_id).limit(1)) is not None


class RunFolderSync:
    """Pushes and pulls one job's run folder (``workdir``) to and from ``store``."""

    def __init__(self, store: ArtifactStore, job_id: int, workdir: Path):
        self.store = store
        self.job_id = job_id
        self.workdir = Path(workdir)
        self._pushed: dict[str, tuple[int, int]] = {}  # path -> (size, mtime_ns) as last pushed or pulled

    def _local_files(self) -> dict[str, Path]:
        out = {}
        for path in self.workdir.rglob("*"):
            if path.is_symlink() or not path.is_file() or TEMP.search(path.name):
                continue  # a link is a from_job reuse (listed already), a temp file an unfinished write
            out[path.relative_to(self.workdir).as_posix()] = path
        return out

    def upload(self, listed: set[str], checkpoints: tuple[str, ...] = ()) -> "Upload":
        """Store the files that are new or changed since the last push (``listed``: the paths the store lists for
        the job now, read by the caller; a file it does not list is stored again). No database session is open:
        an upload may take long, and a write transaction held meanwhile would block every other writer (SQLite
        has one writer at a time). ``checkpoints``: paths of checkpoints the stage has just reported, stored
        under ``checkpoints/`` (where their registered rows point). The files go in one batch
        (``ArtifactStore.put_files``: concurrent PUTs on S3)."""
        local = self._local_files()
        todo: list[tuple[str, Path, tuple[int, int]]] = []
        for rel, path in sorted(local.items()):
            try:
                st = path.stat()
            except FileNotFoundError:
                continue
            stamp = (st.st_size, st.st_mtime_ns)
            if self._pushed.get(rel) != stamp or rel not in listed or rel in checkpoints:
                todo.append((rel, path, stamp))
        stored = self.store.put_files([(path, "checkpoints" if rel in checkpoints else "objects")
                                       for rel, path, _ in todo])
        files = {rel: (put, stamp) for (rel, _, stamp), put in zip(todo, stored)}
        links = {p.relative_to(self.workdir).as_posix() for p in self.workdir.rglob("*") if p.is_symlink()}
        return Upload(files=files, keep=set(local) | links)

    def record(self, session: Session, up: "Upload") -> int:
        """List an upload's files in ``session`` (the caller commits, after checking it still owns the job, then
        calls :meth:`committed`); paths the folder no longer has leave the list. Returns how many were listed."""
        existing = {r.path: r for r in rows(session, self.job_id)}
        for rel, ((key, sha, size), _) in sorted(up.files.items()):
            row = existing.get(rel)
            if row is None:
                session.add(RunFile(job_id=self.job_id, path=rel, key=key, sha256=sha, size_bytes=size,
                                    updated_at=utcnow()))
            elif row.sha256 != sha:
                row.key, row.sha256, row.size_bytes, row.updated_at = key, sha, size, utcnow()
        gone = [rel for rel in existing if rel not in up.keep]
        if gone:  # removed by the stage since: the store's folder follows
            session.execute(delete(RunFile).where(RunFile.job_id == self.job_id, RunFile.path.in_(gone)))
        session.flush()
        return len(up.files)

    def committed(self, up: "Upload") -> None:
        """The upload's rows are committed: its files count as pushed (a push whose commit failed is redone)."""
        for rel, (_, stamp) in up.files.items():
            self._pushed[rel] = stamp

    def pull(self, session: Session, link_prefixes: tuple[str, ...] = ()) -> int:
        """Make the scratch folder what the store holds; returns how many files were fetched or linked. Files
        under ``link_prefixes`` (a from_job's reused stages) are linked when the store is a local folder."""
        listed = rows(session, self.job_id)
        if not listed:
            return 0  # a job that has stored nothing yet (or ran before the store kept run folders)
        n = 0
        want = {r.path for r in listed}
        for rel, path in self._local_files().items():
            if rel not in want:
                path.unlink()  # written after the last push by an attempt that died: not part of the stored run
        for r in listed:
            dest = self.workdir / r.path
            if r.path.startswith(link_prefixes) and self.store.is_local:
                self.store.link_or_fetch(r.key, r.sha256, dest)
                n += 1
                continue
            if dest.is_file() and not dest.is_symlink() and dest.stat().st_size == r.size_bytes \
                    and sha256_of(dest) == r.sha256:
                pass  # this machine's copy is the stored one
            else:
                if dest.is_symlink():
                    dest.unlink()
                self.store.fetch(r.key, r.sha256, dest)
                n += 1
            st = dest.stat()
            self._pushed[r.path] = (st.st_size, st.st_mtime_ns)
        return n


def copy_stage_rows(session: Session, source_job_id: int, job_id: int, stages: list[str]) -> int:
    """List the source job's files of ``stages`` in ``job_id``'s run folder too (from_job); returns how many.
    Idempotent: a retry finds them listed."""
    have = {r.path for r in rows(session, job_id)}
    n = 0
    for r in rows(session, source_job_id):
        if r.path.split("/", 1)[0] in stages and r.path not in have:
            session.add(RunFile(job_id=job_id, path=r.path, key=r.key, sha256=r.sha256, size_bytes=r.size_bytes,
                                updated_at=utcnow()))
            n += 1
    session.flush()
    return n

