"""Stream a folder as a .tar.gz without building it in memory or on disk: tar headers from ``tarfile.TarInfo``,
file bytes read in chunks, the stream compressed by ``zlib`` in gzip framing. Nothing outside the folder gets in:
the walk does not follow symlinks, a symlink is kept (as a link) only when its target stays inside the folder,
and each file is opened one path level at a time, every folder relative to its parent's descriptor and with
``O_NOFOLLOW | O_DIRECTORY``, the file itself with ``O_NOFOLLOW``. So a file, or any folder above it, swapped
for a link during the download is not read: replacing ``RUN/stage1`` by a link to ``/etc`` after the walk makes
``stage1/passwd`` unopenable (ELOOP / ENOTDIR), not the server's ``/etc/passwd``."""
from __future__ import annotations

import os
import stat
import tarfile
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

CHUNK = 1 << 20
BLOCK = tarfile.BLOCKSIZE  # 512
RECORD = tarfile.RECORDSIZE  # 20 blocks: what tar pads an archive to


@dataclass(frozen=True)
class Member:
    path: Path  # on disk
    name: str  # in the archive
    kind: str  # "dir", "file" or "link"
    linkname: str = ""
    root: Path | None = None  # the archived folder; a file is opened level by level from it
    parts: tuple[str, ...] = ()  # the path's levels below root


def plan(root: Path, prefix: str) -> tuple[list[Member], list[str]]:
    """The archive's members under ``prefix/`` and the relative paths left out (symlinks leaving the folder,
    sockets and other special files), sorted so that one folder always gives the same archive."""
    root = Path(root)
    real_root = root.resolve()
    members = [Member(root, prefix, "dir")]
    left_out: list[str] = []
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        dirnames.sort()
        here = Path(dirpath)
        for name in sorted(dirnames + filenames):
            path = here / name
            rel = path.relative_to(root).as_posix()
            try:
                st = path.lstat()
            except FileNotFoundError:  # removed during the walk (a running job's temp file)
                continue
            if stat.S_ISLNK(st.st_mode):
                target = (here / os.readlink(path)).resolve()
                if target == real_root or real_root in target.parents:
                    members.append(Member(path, f"{prefix}/{rel}", "link",
                                          os.path.relpath(target, here.resolve())))
                else:
                    left_out.append(rel)
            elif stat.S_ISDIR(st.st_mode):
                members.append(Member(path, f"{prefix}/{rel}", "dir"))
            elif stat.S_ISREG(st.st_mode):
                members.append(Member(path, f"{prefix}/{rel}", "file", root=root,
                                      parts=tuple(path.relative_to(root).parts)))
            else:
                left_out.append(rel)
    return members, left_out


class _DirStat:  # a stored run folder's folders exist only as key prefixes
    st_mtime = 0
    st_mode = stat.S_IFDIR | 0o755


_DIR_STAT = _DirStat()


def _header(m: Member, st: os.stat_result, size: int = 0) -> bytes:
    info = tarfile.TarInfo(m.name)
    info.mtime = int(st.st_mtime)
    info.mode = stat.S_IMODE(st.st_mode)
    if m.kind == "dir":
        info.type = tarfile.DIRTYPE
    elif m.kind == "link":
        info.type, info.linkname = tarfile.SYMTYPE, m.linkname
    else:
        info.size = size
    return info.tobuf(tarfile.PAX_FORMAT, "utf-8", "surrogateescape")


NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
DIRECTORY = getattr(os, "O_DIRECTORY", 0)


def open_beneath(root: Path, parts: tuple[str, ...]) -> int:
    """A read descriptor of ``root/parts...``, opened level by level: ``root`` and each folder below it with
    ``O_NOFOLLOW | O_DIRECTORY`` relative to its parent's descriptor, the file with ``O_NOFOLLOW | O_NONBLOCK`` (a
    FIFO swapped in does not block the download). Raises OSError when any level is a link or not a folder."""
    fd = os.open(root, os.O_RDONLY | DIRECTORY | NOFOLLOW)
    try:
        for part in parts[:-1]:
            child = os.open(part, os.O_RDONLY | DIRECTORY | NOFOLLOW, dir_fd=fd)
            os.close(fd)
            fd = child
        return os.open(parts[-1], os.O_RDONLY | NOFOLLOW | getattr(os, "O_NONBLOCK", 0), dir_fd=fd)
    finally:
        os.close(fd)


def _file_blocks(m: Member) -> Iterator[bytes]:
    """Header and content of one regular file. The header's size is the size when opened; a file that grows
    meanwhile is cut there and one that shrinks is padded with zeros, so the archive stays well-formed."""
    try:
        if m.root is not None and m.parts:
            fd = open_beneath(m.root, m.parts)
        else:
            fd = os.open(m.path, os.O_RDONLY | NOFOLLOW | getattr(os, "O_NONBLOCK", 0))
    except OSError:  # gone, or it or a folder above it replaced by a symlink (ELOOP, ENOTDIR) since the walk
        return
    with os.fdopen(fd, "rb") as f:
        st = os.fstat(f.fileno())
        if not stat.S_ISREG(st.st_mode):
            return
        size = st.st_size
        yield _header(m, st, size)
        left = size
        while left:
            data = f.read(min(CHUNK, left))
            if not data:
                break
            left -= len(data)
            yield data
        if left:
            yield bytes(left)
    if size % BLOCK:
        yield bytes(BLOCK - size % BLOCK)


def _tar_blocks(members) -> Iterator[bytes]:
    total = 0
    for m in members:
        if m.kind == "file":
            parts = _file_blocks(m)
        else:
            try:
                st = m.path.lstat() if m.path != Path(".") else _DIR_STAT
                parts = iter([_header(m, st)])
            except FileNotFoundError:
                continue
        for part in parts:
            total += len(part)
            yield part
    end = 2 * BLOCK
    end += (-(total + end)) % RECORD
    yield bytes(end)


def store_members(store, rows, prefix: str) -> Iterator[Member]:
    """A stored run folder's members (``backend.artifacts.runfiles``: rows of ``run_files``), each object checked
    against its sha256 as it is read (a corrupted one stops the download, naming it); an object store's are
    fetched into a temp file one at a time, removed once archived."""
    members = [Member(Path("."), prefix, "dir")]
    dirs = sorted({"/".join(r.path.split("/")[:i]) for r in rows for i in range(1, r.path.count("/") + 1)})
    yield from members
    for d in dirs:
        yield Member(Path("."), f"{prefix}/{d}", "dir")
    for r in sorted(rows, key=lambda r: r.path):
        path, temporary = store.verified_local_copy(r.key, r.sha256)
        try:
            yield Member(path, f"{prefix}/{r.path}", "file")
        finally:
            if temporary:
                path.unlink(missing_ok=True)


def stream_tar_gz(members, level: int = 6) -> Iterator[bytes]:
    """The archive of ``members`` (a list, or an iterator yielding each member when its file can be read) as gzip
    chunks of about ``CHUNK`` bytes or less."""
    gz = zlib.compressobj(level, zlib.DEFLATED, 16 + zlib.MAX_WBITS)  # 16+: gzip header and trailer
    for block in _tar_blocks(members):
        out = gz.compress(block)
        if out:
            yield out
    yield gz.flush()
