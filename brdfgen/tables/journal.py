"""A resumable temporary file: the partial output of a streamed bake plus a journal of
the cell ranges already written, renamed over the final name only when complete.

Layout next to the output ``DIR/NAME``::

    DIR/.brdfgen-tmp-NAME.<key>.part           the output being written, full size
    DIR/.brdfgen-tmp-NAME.<key>.part.journal   line 1: JSON {"key", "size", "cells"};
                                               then one "START END" line per written range

``key`` hashes everything that determines the bytes (material, options, spec, format,
precision, device, package and kernel versions), so a journal is only ever resumed by
the same bake.  A range is journalled only after its bytes are written and fdatasync'ed,
so after a crash (exception, Ctrl-C, SIGKILL) the journal never claims more than the file
holds; a torn last line is ignored.  The prefix is :data:`brdfgen.io.atomic.TEMP_PREFIX`:
such files are safe to delete.  Two processes baking the same key are refused (flock).

The names are predictable (a resume must find them), so they are never trusted
(docs/scenes.md, "Safety guarantees"): both files are opened with ``O_NOFOLLOW``, a new
partial file is created with ``O_EXCL`` after whatever sat at its name (a stale file, a
planted symbolic link) is unlinked -- unlinking a link never touches its target -- and a
partial file is resumed only when it and its journal are regular files owned by this
user with no other name (:func:`brdfgen.io.atomic.is_private_file`), of the expected
size, with the expected header and a journal head naming this bake.  The rename checks
that the name still holds the file written (:func:`brdfgen.io.atomic.publish`).  Names
longer than the file system allows are shortened (:func:`brdfgen.io.atomic.temp_stem`).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import json
import os
import time
from pathlib import Path

from ..errors import InputError, display_path
from ..io.atomic import check_path, is_private_file, name_limit, publish, temp_stem

__all__ = ["PartialFile", "merge_ranges", "missing_ranges", "fsync_dir"]


def merge_ranges(ranges) -> list:
    """Sorted union of half-open [start, end) ranges."""
    out = []
    for s, e in sorted(r for r in ranges if r[1] > r[0]):
        if out and s <= out[-1][1]:
            out[-1] = (out[-1][0], max(out[-1][1], e))
        else:
            out.append((s, e))
    return out


def missing_ranges(done, total: int) -> list:
    """The parts of [0, total) not covered by ``done``."""
    out, pos = [], 0
    for s, e in merge_ranges(done):
        if s > pos:
            out.append((pos, min(s, total)))
        pos = max(pos, e)
    if pos < total:
        out.append((pos, total))
    return out


def fsync_dir(path: Path) -> None:
    """fsync a folder (a rename in it on disk); errors ignored."""
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


#: The journal's name is the partial file's plus this.
JOURNAL_SUFFIX = ".journal"
_NOFOLLOW = os.O_NOFOLLOW | os.O_CLOEXEC
#: Attempts at creating a file whose name keeps being taken by something else.
_CREATE_TRIES = 3
#: A journal larger than this is not read (not one brdfgen wrote: a line per synced
#: range, about one a second); the bake starts afresh.
MAX_JOURNAL_BYTES = 64 << 20
#: Bytes of cells written between two syncs at most (besides PartialFile.sync_interval):
#: each sync drops the synced pages from the page cache (drop_cached_pages), so the cache
#: a bake fills stays this small -- the fewer pages a write needs fresh, the cheaper it is
#: (docs/performance.md "Scene bakes").
SYNC_BYTES = 64 << 20


def partial_names(path, key: str) -> tuple:
    """(partial file, journal) paths of the bake of ``path`` keyed by ``key``:
    ``.brdfgen-tmp-NAME.<key[:16]>.part`` and ``….part.journal``, NAME shortened when the
    two would not fit the file system's name limit."""
    path = Path(path)
    tail = f".{key[:16]}.part"
    stem = temp_stem(path.name, len(os.fsencode(tail + JOURNAL_SUFFIX)),
                     name_limit(path.parent))
    tmp = path.parent / (stem + tail)
    return tmp, Path(str(tmp) + JOURNAL_SUFFIX)


def _unlink_in_the_way(path: Path, what: str) -> None:
    """Remove whatever sits at ``path`` (a stale temporary file, a planted link: the link
    itself goes, never what it points to); a folder there is an error."""
    try:
        os.unlink(path)
    except FileNotFoundError:
        pass
    except (IsADirectoryError, PermissionError) as exc:
        raise InputError(display_path(path), f"cannot replace what is at the {what}'s name "
                         f"({exc.strerror}); remove it") from None


def _create_private(path: Path, what: str, flags: int = 0) -> int:
    """A new file at ``path`` (O_CREAT | O_EXCL | O_NOFOLLOW), after removing what was
    there; InputError when the name keeps being taken."""
    for _ in range(_CREATE_TRIES):
        _unlink_in_the_way(path, what)
        try:
            return os.open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL | _NOFOLLOW | flags, 0o644)
        except FileExistsError:
            continue
    raise InputError(display_path(path), f"cannot create the {what}: its name keeps being "
                     "taken by another file")


def _open_journal(path: Path):
    """The journal at ``path`` opened for reading and appending: the existing one when it
    is a private regular file (:func:`is_private_file`), else a new one in its place."""
    flags = os.O_RDWR | os.O_CREAT | os.O_APPEND | _NOFOLLOW
    try:
        fd = os.open(path, flags, 0o644)
    except OSError as exc:
        if exc.errno not in (errno.ELOOP, errno.EISDIR):
            raise
        fd = None
    if fd is not None and not is_private_file(os.fstat(fd)):
        os.close(fd)
        fd = None
    if fd is None:
        fd = _create_private(path, "journal", os.O_APPEND)
    return os.fdopen(fd, "a+")


def drop_cached_pages(fd: int, offset: int = 0, length: int = 0) -> None:
    """Ask the kernel to drop the cached pages of bytes [offset, offset + length) of the
    file (length 0: to its end) -- clean pages of a table written and synced, or read
    once: a table is not read back while it is baked, nor twice while it is
    fingerprinted.  Without it a table's gigabytes stay in the page cache and every
    further write() or read() pays for growing it, several times the copy itself on the
    reference machine (docs/performance.md "Scene bakes", measured by ``brdfgen bench
    bake``).  Advisory: a file system without a page cache to drop (tmpfs) ignores it."""
    with contextlib.suppress(OSError, AttributeError):
        os.posix_fadvise(fd, offset, length, os.POSIX_FADV_DONTNEED)


class PartialFile:
    """The temporary output of one bake.  ``open()`` creates it (writing ``header`` and
    sizing it to ``size`` bytes) or, with ``resume`` and a matching journal, reopens it;
    ``done`` then lists the cell ranges already written."""

    def __init__(self, path, key: str, header: bytes, size: int, cells: int,
                 resume: bool = True, sync_interval: float = 1.0):
        self.path = Path(check_path(path, "path"))
        self.key = key
        self.header = header
        self.size = size
        self.cells = cells
        self.resume = resume
        self.sync_interval = sync_interval
        self.tmp, self.journal = partial_names(self.path, key)
        self.fd = None
        self.jf = None
        self._ident = None
        self.done: list = []
        self._pending: list = []
        self._pending_cells = 0
        self._last_sync = time.monotonic()

    # -- opening ----------------------------------------------------------------------
    def open(self) -> "PartialFile":
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.jf = _open_journal(self.journal)
        try:
            fcntl.flock(self.jf.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self.jf.close()
            self.jf = None
            raise InputError("path", f"another brdfgen process is baking the same table into "
                             f"{self.path} (lock on {self.journal.name})") from None
        done = self._load_journal() if self.resume else None
        if done is None:
            self._create()
        else:
            self.done = done
        return self

    def _load_journal(self):
        """Ranges recorded by a matching journal whose file is intact, else None; on
        success the partial file is open in ``self.fd``.  Resumed only when the partial
        file is a private regular file (opened without following a link) of the
        expected size starting with the expected header, and the journal's head names
        this bake."""
        try:
            fd = os.open(self.tmp, os.O_RDWR | _NOFOLLOW)
        except OSError:
            return None
        st = os.fstat(fd)
        ok = is_private_file(st) and st.st_size == self.size and \
            os.pread(fd, len(self.header), 0) == self.header
        ranges = self._journal_ranges() if ok else None
        if ranges is None:
            os.close(fd)
            return None
        self.fd = fd
        return ranges

    def _journal_ranges(self):
        """The ranges the journal records when its head names this bake, else None."""
        if os.fstat(self.jf.fileno()).st_size > MAX_JOURNAL_BYTES:
            return None
        self.jf.seek(0)
        try:
            lines = self.jf.read().splitlines()
            head = json.loads(lines[0])
        except (IndexError, ValueError):
            return None
        if head != self._head():
            return None
        ranges = []
        for line in lines[1:]:
            parts = line.split()
            if len(parts) == 2 and all(p.isdigit() for p in parts):
                s, e = int(parts[0]), int(parts[1])
                if 0 <= s < e <= self.cells:
                    ranges.append((s, e))
        return merge_ranges(ranges)

    def _head(self) -> dict:
        return {"key": self.key, "size": self.size, "cells": self.cells}

    def _create(self) -> None:
        # never opened where it stands: a stale partial file or a link planted at the
        # predictable name is removed, and the new file created exclusively
        self.fd = _create_private(self.tmp, "partial file")
        self.pwrite(0, self.header)
        os.ftruncate(self.fd, self.size)
        self.jf.seek(0)
        self.jf.truncate()
        self.jf.write(json.dumps(self._head()) + "\n")
        self.jf.flush()
        os.fsync(self.jf.fileno())
        self.done = []

    # -- writing ----------------------------------------------------------------------
    def pwrite(self, offset: int, data) -> None:
        view = memoryview(data).cast("B")
        while view.nbytes:
            n = os.pwrite(self.fd, view, offset)
            view = view[n:]
            offset += n

    def record(self, start: int, end: int, force: bool = False) -> None:
        """Note that cells [start, end) are written; journal them (after fdatasync) once
        ``sync_interval`` seconds have passed or SYNC_BYTES of cells are pending, or now
        with ``force``."""
        self._pending.append((start, end))
        self._pending_cells += end - start
        now = time.monotonic()
        cell_bytes = (self.size - len(self.header)) / max(self.cells, 1)
        if force or now - self._last_sync >= self.sync_interval or \
                self._pending_cells * cell_bytes >= SYNC_BYTES:
            self.sync()

    def sync(self) -> None:
        if not self._pending:
            return
        os.fdatasync(self.fd)
        drop_cached_pages(self.fd)
        self.jf.write("".join(f"{s} {e}\n" for s, e in self._pending))
        self.jf.flush()
        os.fsync(self.jf.fileno())
        self.done = merge_ranges(self.done + self._pending)
        self._pending = []
        self._pending_cells = 0
        self._last_sync = time.monotonic()

    def read_range(self, offset: int, n: int) -> bytes:
        return os.pread(self.fd, n, offset)

    def sha256(self, offset: int = 0) -> str:
        """SHA-256 (hex) of the partial file's bytes from ``offset`` to its end, read
        through the open file (never by name), in blocks of 4 MiB."""
        h = hashlib.sha256()
        for off in range(offset, self.size, 1 << 22):
            h.update(self.read_range(off, min(1 << 22, self.size - off)))
        return h.hexdigest()

    # -- finishing --------------------------------------------------------------------
    def commit(self) -> None:
        """fsync, rename over the final name, remove the journal (:meth:`seal`, then
        :meth:`publish`)."""
        self.seal()
        self.publish()

    def seal(self) -> None:
        """Journal what is pending, fsync and close the file: complete under its
        temporary name (still resumable: a kill now leaves every range journalled).
        Records the file's (device, inode) for :meth:`publish`'s check."""
        self.sync()
        os.fsync(self.fd)
        st = os.fstat(self.fd)
        self._ident = (st.st_dev, st.st_ino)
        os.close(self.fd)
        self.fd = None

    def publish(self) -> None:
        """Rename the sealed file over the final name -- only if the temporary name still
        holds the file written (:func:`brdfgen.io.atomic.publish`: never a link, never a
        file swapped in) -- and remove the journal."""
        publish(self.tmp, self.path, self._ident)
        self._close_journal(remove=True)

    def abandon(self, keep: bool) -> None:
        """After a failure: keep the partial file and journal for a resume, or delete both."""
        with contextlib.suppress(OSError):
            if keep:
                self.sync()
        if self.fd is not None:
            with contextlib.suppress(OSError):
                os.close(self.fd)
            self.fd = None
        if not keep:
            with contextlib.suppress(FileNotFoundError):
                self.tmp.unlink()
        self._close_journal(remove=not keep)

    def _close_journal(self, remove: bool) -> None:
        if self.jf is None:
            return
        if remove:
            with contextlib.suppress(FileNotFoundError):
                self.journal.unlink()
        self.jf.close()   # closing releases the flock
        self.jf = None
