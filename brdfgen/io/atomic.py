"""Atomic file writes: a temporary file in the destination folder, fsync, then rename.

An interrupted write (exception, Ctrl-C, SIGKILL) never leaves a truncated file under the
final name: the old file, if any, stays until the new one is complete (DESIGN.md §4).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

__all__ = ["atomic_path", "atomic_write_bytes", "TEMP_PREFIX"]

#: Prefix of in-progress files; anything named like this is safe to delete.
TEMP_PREFIX = ".brdfgen-tmp-"


@contextlib.contextmanager
def atomic_path(path, suffix: str | None = None):
    """Yield a temporary path next to ``path``; on success fsync it and rename it over
    ``path``; on failure remove it.  ``suffix`` keeps an extension that writers need
    (the OpenEXR library picks nothing from it, but numpy's save appends .npy)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    suffix = path.suffix if suffix is None else suffix
    fd, tmp = tempfile.mkstemp(prefix=TEMP_PREFIX + path.name + ".", suffix=suffix,
                               dir=path.parent)
    # mkstemp creates 0600 files; give the result the permissions open() would (umask)
    umask = os.umask(0)
    os.umask(umask)
    os.fchmod(fd, 0o666 & ~umask)
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
        with contextlib.suppress(OSError):
            dfd = os.open(path.parent, os.O_RDONLY)
            try:
                os.fsync(dfd)
            finally:
                os.close(dfd)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def atomic_write_bytes(path, data: bytes):
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
