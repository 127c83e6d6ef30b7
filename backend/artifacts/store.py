"""The artifact store, addressed by URL (``FARDP_ARTIFACT_URL``): a folder (``file:///path`` or a plain path: the
embedded default, or a shared file system's mount) or an S3-compatible bucket (``s3://bucket/prefix`` with
``FARDP_ARTIFACT_ENDPOINT_URL`` for MinIO or Ceph RGW), both through fsspec (s3fs for S3).

Objects are content-addressed, ``<prefix>/<sha[:2]>/<sha><suffix>`` (``checkpoints/`` for registered checkpoints,
``objects/`` for the other files of a run folder), so the same bytes are stored once and a key never changes
meaning. A write is atomic, so no reader (and no later attempt of a job whose worker was killed mid-copy) sees
half an object under its final name:

- in a folder, the file is copied to ``tmp/<uuid>.part``, fsynced and renamed into place (``os.replace`` is
  atomic within one file system, also on NFS);
- on S3 there is no rename; a PUT (or a multipart upload, which s3fs uses for large files) makes the object
  visible only once all of it has arrived (S3's write semantics: an object is whole or absent), so the object
  is written under its final key directly.

Every read checks the sha256 against the one the database recorded: a corrupted object is refused, naming it
(:class:`CorruptObject`). A store that cannot be reached raises :class:`StoreUnavailable` naming its URL.
"""
from __future__ import annotations

import hashlib
import os
import tempfile
import uuid
from pathlib import Path

CHUNK = 1 << 20
SMALL = 8 << 20  # an object store's files up to this size are PUT from memory, a batch at a time (put_files)
BATCH_BYTES = 64 << 20  # at most this much of them held in memory at once
FETCH_BLOCK = 16 << 20  # an object store read fetches this much per request (one GET for most checkpoints)


class StoreError(OSError):
    """The artifact store refused or failed a request."""


class StoreUnavailable(StoreError):
    """The artifact store could not be reached (down, wrong URL, no network)."""


class CorruptObject(StoreError):
    """An object's bytes do not match the sha256 recorded for it."""


def content_key(prefix: str, sha: str, src: Path) -> str:
    return f"{prefix}/{sha[:2]}/{sha}{''.join(Path(src).suffixes)[-16:]}"


class ArtifactStore:
    """One store. ``local_root`` is the folder of a folder store (None for an object store)."""

    def __init__(self, url: str, endpoint_url: str | None = None, timeout_s: float = 10.0):
        import fsspec

        self.url = url.rstrip("/")
        protocol = fsspec.core.split_protocol(self.url)[0] or "file"
        self.is_local = protocol in ("file", "local")
        if self.is_local:
            self.local_root: Path | None = Path(fsspec.core.strip_protocol(self.url) if "://" in self.url
                                                else self.url).expanduser().resolve()
            self.fs = fsspec.filesystem("file")
            self.base = str(self.local_root)
        else:
            self.local_root = None
            # fsspec's instance cache: one client per (URL, options) and process (fsspec drops it in a forked child),
            # so a job's or a request's store does not build a new S3 client (a fraction of a second each); listings
            # are not cached (another worker writes the same store)
            options: dict = {"use_listings_cache": False}
            if protocol == "s3":
                # a store that is down fails an attempt within seconds, not after botocore's long retry ladder
                options.update(config_kwargs={"connect_timeout": timeout_s, "read_timeout": timeout_s,
                                                         "retries": {"max_attempts": 2, "mode": "standard"}})
                if endpoint_url:
                    options["client_kwargs"] = {"endpoint_url": endpoint_url}
            self.fs, self.base = fsspec.core.url_to_fs(self.url, **options)
            if hasattr(self.fs, "retries"):
                self.fs.retries = 2  # s3fs's own retry of transient errors (a class attribute, default 5)
            self.base = self.base.rstrip("/")

    @classmethod
    def from_settings(cls, settings) -> "ArtifactStore":
        return cls(settings.resolved_artifact_url, settings.artifact_endpoint_url, settings.artifact_timeout_s)

    def __repr__(self) -> str:
        return f"ArtifactStore({self.url!r})"

    def _full(self, key: str) -> str:
        return f"{self.base}/{key}"

    def describe(self, key: str) -> str:
        return f"{self.url}/{key}"

    def _wrap(self, e: Exception, what: str) -> StoreError:
        if isinstance(e, StoreError):
            return e
        name = type(e).__name__
        cls = StoreUnavailable if ("Connect" in name or "Timeout" in name or isinstance(e, ConnectionError)
                                   or "Could not connect" in str(e)) else StoreError
        return cls(f"artifact store {self.url}: {what} failed ({name}: {e})")

    # ---- writes -------------------------------------------------------------------------------------------------
    def put_file(self, src: Path, prefix: str = "objects", sha: str | None = None) -> tuple[str, str, int]:
        """Store ``src`` under its content's key; returns (key, sha256, size). Idempotent."""
        src = Path(src)
        if self.local_root is not None:
            return self._put_local(src, prefix)
        sha = sha or sha256_of(src)
        key = content_key(prefix, sha, src)
        size = src.stat().st_size
        try:
            if not self._exists_remote(key, size):
                self.fs.put_file(str(src), self._full(key))  # S3 PUT: the object appears whole or not at all
        except Exception as e:  # noqa: BLE001 - named and classified for the job's message
            raise self._wrap(e, f"writing {key}") from e
        return key, sha, size

    def put_files(self, items: list[tuple[Path, str]]) -> list[tuple[str, str, int]]:
        """Store several files at once (``items``: (path, prefix)); returns (key, sha256, size) for each, in order.

        On an object store a small file (up to ``SMALL`` bytes) is read once, hashed from those bytes and PUT from
        them, all of a batch concurrently (fsspec's ``pipe``, one request per object, in flight together): the
        object's bytes are the bytes its key names, even if the file is replaced meanwhile, and a PUT of bytes the
        store already holds rewrites the same content, so no look-up comes first. A larger file goes through
        :meth:`put_file` (a look-up, then a PUT or multipart upload only if the store lacks it)."""
        if self.local_root is not None:
            return [self._put_local(Path(src), prefix) for src, prefix in items]
        out: list[tuple[str, str, int] | None] = [None] * len(items)
        batch: dict[str, bytes] = {}
        held = 0
        for i, (src, prefix) in enumerate(items):
            src = Path(src)
            if src.stat().st_size > SMALL:
                out[i] = self.put_file(src, prefix)
                continue
            data = src.read_bytes()
            sha = hashlib.sha256(data).hexdigest()
            key = content_key(prefix, sha, src)
            out[i] = (key, sha, len(data))
            batch[self._full(key)] = data
            held += len(data)
            if held >= BATCH_BYTES:  # a bounded amount of memory per batch
                self._pipe(batch)
                batch, held = {}, 0
        if batch:
            self._pipe(batch)
        return out  # type: ignore[return-value]

    def _pipe(self, blobs: dict[str, bytes]) -> None:
        try:
            self.fs.pipe(blobs)  # concurrent PUTs; each object appears whole or not at all
        except Exception as e:  # noqa: BLE001 - named and classified for the job's message
            raise self._wrap(e, f"writing {len(blobs)} object(s)") from e

    def _exists_remote(self, key: str, size: int) -> bool:
        try:
            return int(self.fs.info(self._full(key)).get("size", -1)) == size
        except FileNotFoundError:
            return False

    def _put_local(self, src: Path, prefix: str) -> tuple[str, str, int]:
        root = self.local_root
        tmp_dir = root / "tmp"
        tmp = tmp_dir / f"{uuid.uuid4().hex}.part"
        try:  # a folder store that is not there (an unmounted share) or not writable is an unreachable store
            tmp_dir.mkdir(parents=True, exist_ok=True)
            fout = open(tmp, "wb")
        except OSError as e:
            raise StoreUnavailable(f"artifact store {self.url}: cannot write to it ({type(e).__name__}: {e})") from e
        digest = hashlib.sha256()
        size = 0
        try:
            with open(src, "rb") as fin, fout:
                while chunk := fin.read(CHUNK):
                    digest.update(chunk)
                    fout.write(chunk)
                    size += len(chunk)
                fout.flush()
                os.fsync(fout.fileno())
            sha = digest.hexdigest()
            key = content_key(prefix, sha, src)
            dest = root / key
            dest.parent.mkdir(parents=True, exist_ok=True)
            if dest.exists():
                tmp.unlink()
            else:
                os.replace(tmp, dest)
                _fsync_dir(dest.parent)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        return key, sha, size

    def delete(self, key: str) -> None:
        if self.local_root is not None:
            (self.local_root / key).unlink(missing_ok=True)
            return
        try:
            self.fs.rm_file(self._full(key))
        except FileNotFoundError:
            pass
        except Exception as e:  # noqa: BLE001
            raise self._wrap(e, f"deleting {key}") from e

    # ---- reads --------------------------------------------------------------------------------------------------
    def exists(self, key: str) -> bool:
        if self.local_root is not None:
            return (self.local_root / key).is_file()
        try:
            return self.fs.exists(self._full(key))
        except Exception as e:  # noqa: BLE001
            raise self._wrap(e, f"looking up {key}") from e

    def fetch(self, key: str, sha: str, dest: Path) -> Path:
        """Copy the object to ``dest`` (atomically: a temp name beside it, then a rename), refusing it unless its
        bytes hash to ``sha``. The object's bytes are checked as they are copied."""
        dest = Path(dest)
        dest.parent.mkdir(parents=True, exist_ok=True)
        tmp = dest.with_name(f".{dest.name}.fetch-{uuid.uuid4().hex[:8]}.tmp")
        digest = hashlib.sha256()
        try:
            try:
                src = open(self.local_root / key, "rb") if self.local_root is not None else self.fs.open(
                    self._full(key), "rb", block_size=FETCH_BLOCK)
            except FileNotFoundError:
                raise FileNotFoundError(f"artifact store {self.url} has no object {key} (deleted?)") from None
            with src as fin, open(tmp, "wb") as fout:
                while chunk := fin.read(CHUNK):
                    digest.update(chunk)
                    fout.write(chunk)
            if digest.hexdigest() != sha:
                raise CorruptObject(f"artifact store object {self.describe(key)} is corrupt: its sha256 is "
                                    f"{digest.hexdigest()}, the database recorded {sha}; refused")
            os.replace(tmp, dest)
        except (StoreError, FileNotFoundError):
            tmp.unlink(missing_ok=True)
            raise
        except Exception as e:  # noqa: BLE001
            tmp.unlink(missing_ok=True)
            raise self._wrap(e, f"reading {key}") from e
        return dest

    def link_or_fetch(self, key: str, sha: str, dest: Path) -> Path:
        """A folder store's object is checked and symlinked read-only (no copy: one disk); an object store's
        is fetched."""
        if self.local_root is None:
            return self.fetch(key, sha, dest)
        target = self.local_root / key
        if not target.is_file():
            raise FileNotFoundError(f"artifact store {self.url} has no object {key} (deleted?)")
        if sha256_of(target) != sha:
            raise CorruptObject(f"artifact store object {self.describe(key)} is corrupt: its sha256 does not match "
                                f"the {sha} the database recorded; refused")
        dest = Path(dest)
        dest.parent.mkdir(parents=True, exist_ok=True)
        if dest.is_symlink() and Path(os.readlink(dest)) == target:
            return dest
        if dest.exists() or dest.is_symlink():
            dest.unlink()
        dest.symlink_to(target)
        return dest

    def verified_local_copy(self, key: str, sha: str) -> tuple[Path, bool]:
        """A checked file of the object to read: the store's own file for a folder store, else a temp copy.
        Returns (path, is_temporary)."""
        if self.local_root is not None:
            path = self.local_root / key
            if not path.is_file():
                raise FileNotFoundError(f"artifact store {self.url} has no object {key}")
            if sha256_of(path) != sha:
                raise CorruptObject(f"artifact store object {self.describe(key)} is corrupt: its sha256 does not "
                                    f"match the {sha} the database recorded; refused")
            return path, False
        fd, tmp = tempfile.mkstemp(prefix="fardp-store-", suffix=Path(key).suffix)
        os.close(fd)
        try:
            return self.fetch(key, sha, Path(tmp)), True
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise


def store_file(root: Path, src: Path) -> tuple[str, str, int]:
    """Copy ``src`` into the folder store at ``root`` (checkpoints/); returns (key, sha256, size)."""
    return ArtifactStore(str(root)).put_file(src, prefix="checkpoints")


def sha256_of(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(CHUNK):
            digest.update(chunk)
    return digest.hexdigest()


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
