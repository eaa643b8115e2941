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
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import time
from pathlib import Path

from ..errors import InputError
from ..io.atomic import TEMP_PREFIX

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


class PartialFile:
    """The temporary output of one bake.  ``open()`` creates it (writing ``header`` and
    sizing it to ``size`` bytes) or, with ``resume`` and a matching journal, reopens it;
    ``done`` then lists the cell ranges already written."""

    def __init__(self, path, key: str, header: bytes, size: int, cells: int,
                 resume: bool = True, sync_interval: float = 1.0):
        self.path = Path(path)
        self.key = key
        self.header = header
        self.size = size
        self.cells = cells
        self.resume = resume
        self.sync_interval = sync_interval
        self.tmp = self.path.parent / f"{TEMP_PREFIX}{self.path.name}.{key[:16]}.part"
        self.journal = Path(str(self.tmp) + ".journal")
        self.fd = None
        self.jf = None
        self.done: list = []
        self._pending: list = []
        self._last_sync = time.monotonic()

    # -- opening ----------------------------------------------------------------------
    def open(self) -> "PartialFile":
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.jf = open(self.journal, "a+")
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
            self.fd = os.open(self.tmp, os.O_RDWR)
            self.done = done
        return self

    def _load_journal(self):
        """Ranges recorded by a matching journal whose file is intact, else None."""
        if not self.tmp.is_file() or self.tmp.stat().st_size != self.size:
            return None
        self.jf.seek(0)
        lines = self.jf.read().splitlines()
        try:
            head = json.loads(lines[0])
        except (IndexError, ValueError):
            return None
        if head != self._head():
            return None
        with open(self.tmp, "rb") as f:
            if f.read(len(self.header)) != self.header:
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
        self.fd = os.open(self.tmp, os.O_RDWR | os.O_CREAT | os.O_TRUNC, 0o644)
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
        """Note that cells [start, end) are written; journal them (after fdatasync) at
        most every ``sync_interval`` seconds, or now with ``force``."""
        self._pending.append((start, end))
        now = time.monotonic()
        if force or now - self._last_sync >= self.sync_interval:
            self.sync()

    def sync(self) -> None:
        if not self._pending:
            return
        os.fdatasync(self.fd)
        self.jf.write("".join(f"{s} {e}\n" for s, e in self._pending))
        self.jf.flush()
        os.fsync(self.jf.fileno())
        self.done = merge_ranges(self.done + self._pending)
        self._pending = []
        self._last_sync = time.monotonic()

    def read_range(self, offset: int, n: int) -> bytes:
        return os.pread(self.fd, n, offset)

    # -- finishing --------------------------------------------------------------------
    def commit(self) -> None:
        """fsync, rename over the final name, remove the journal (:meth:`seal`, then
        :meth:`publish`)."""
        self.seal()
        self.publish()

    def seal(self) -> None:
        """Journal what is pending, fsync and close the file: complete under its
        temporary name (still resumable: a kill now leaves every range journalled)."""
        self.sync()
        os.fsync(self.fd)
        os.close(self.fd)
        self.fd = None

    def publish(self) -> None:
        """Rename the sealed file over the final name, remove the journal."""
        os.replace(self.tmp, self.path)
        fsync_dir(self.path.parent)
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
