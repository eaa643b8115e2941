"""Atomic file writes: a temporary file in the destination folder, fsync, then rename.

An interrupted write (exception, Ctrl-C, SIGKILL) never leaves a truncated file under the
final name: the old file, if any, stays until the new one is complete (docs/design.md §4).

Temporary files are created safely (docs/scenes.md, "Safety guarantees"): with
``O_CREAT | O_EXCL | O_NOFOLLOW`` under a name nobody else chose, so a symbolic link or
any other file already sitting at that name is never opened, written through or
truncated; before the rename the temporary name must still be the regular file that was
created (same device and inode), so the rename never publishes a symbolic link or a file
that someone swapped in.  Temporary names always fit the file system's name limit
(:func:`temp_stem`), and paths with a NUL character are refused (:func:`check_path`).
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import os
import stat
import tempfile
from pathlib import Path

from ..errors import InputError, display_path

__all__ = ["atomic_path", "atomic_write_bytes", "TEMP_PREFIX", "check_path", "temp_stem",
           "temp_name", "stands_for", "name_limit", "publish", "is_private_file",
           "NAME_MAX_FALLBACK"]

#: Prefix of in-progress files; anything named like this is safe to delete.
TEMP_PREFIX = ".brdfgen-tmp-"
#: Name length limit (bytes) assumed where the file system does not say (POSIX NAME_MAX
#: of ext4, XFS, btrfs, tmpfs).
NAME_MAX_FALLBACK = 255
#: Hex digits of the SHA-256 of the final name that stand for it in a shortened
#: temporary name.
_NAME_DIGEST = 16
#: Characters mkstemp puts between its prefix and suffix.
_MKSTEMP_RANDOM = 8


def check_path(path, parameter: str = "path"):
    """``path`` unchanged, or InputError naming ``parameter`` when it cannot name a file:
    not a string or path, empty, or holding a NUL character (which the operating system
    would take as its end)."""
    try:
        raw = os.fspath(path)
    except TypeError:
        raise InputError(parameter, f"expected a file path, got {type(path).__name__}") \
            from None
    if not raw:
        raise InputError(parameter, "empty path")
    if ("\0" if isinstance(raw, str) else b"\0") in raw:
        raise InputError(parameter, f"'{display_path(raw)}' contains a NUL character, which "
                         "no file name can hold")
    return path


def name_limit(folder) -> int:
    """Longest file name (bytes) the file system of ``folder`` (or of its nearest
    existing ancestor) accepts."""
    p = Path(folder)
    while not p.exists() and p != p.parent:
        p = p.parent
    try:
        return int(os.pathconf(p, "PC_NAME_MAX"))
    except (OSError, ValueError):
        return NAME_MAX_FALLBACK


def _fs_len(text: str) -> int:
    return len(os.fsencode(text))


def temp_stem(name: str, reserve: int, limit: int = NAME_MAX_FALLBACK) -> str:
    """The start of a temporary name for the final file name ``name``:
    ``TEMP_PREFIX + name``, or, when that and ``reserve`` more bytes would exceed
    ``limit``, ``TEMP_PREFIX`` + the longest start of ``name`` that fits + ``~`` + the
    first 16 hex digits of the SHA-256 of ``name`` (so two long names sharing a start
    still get different temporary names).  Lengths are bytes in the file system
    encoding; a character is never split."""
    full = TEMP_PREFIX + name
    if _fs_len(full) + reserve <= limit:
        return full
    digest = "~" + hashlib.sha256(os.fsencode(name)).hexdigest()[:_NAME_DIGEST]
    budget = limit - reserve - _fs_len(TEMP_PREFIX + digest)
    if budget < 0:
        raise InputError("path", f"the file system's name limit of {limit} bytes leaves no "
                         f"room for a temporary name next to '{display_path(name)}'")
    keep, used = [], 0
    for ch in name:
        n = _fs_len(ch)
        if used + n > budget:
            break
        keep.append(ch)
        used += n
    return TEMP_PREFIX + "".join(keep) + digest


def temp_name(path, tail: str, reserve: int = 0) -> Path:
    """The temporary name beside ``path`` made of :func:`temp_stem` and ``tail`` (e.g.
    ``".<16 hex>.part.exr"``), leaving ``reserve`` more bytes (a ``.json`` sidecar's) within
    the file system's name limit."""
    path = Path(path)
    stem = temp_stem(path.name, _fs_len(tail) + reserve, name_limit(path.parent))
    return path.parent / (stem + tail)


def stands_for(head: str, names) -> bool:
    """Whether ``head`` -- a temporary name without TEMP_PREFIX and without its tail --
    stands for one of the file names ``names``: it is the name, or :func:`temp_stem`'s
    shortened form of it (a start of it, ``~`` and 16 hex digits of its SHA-256)."""
    if head in names:
        return True
    if len(head) < _NAME_DIGEST + 1 or head[-_NAME_DIGEST - 1] != "~":
        return False
    start, digest = head[:-_NAME_DIGEST - 1], head[-_NAME_DIGEST:]
    return any(n.startswith(start) and
               hashlib.sha256(os.fsencode(n)).hexdigest()[:_NAME_DIGEST] == digest
               for n in names)


def is_private_file(st: os.stat_result) -> bool:
    """Whether a stat result is a file this process may trust as its own temporary
    file: a regular file (not a link, folder or device), owned by this user, with no
    other name (a hard link would let writes reach another file)."""
    return stat.S_ISREG(st.st_mode) and st.st_uid == os.geteuid() and st.st_nlink == 1


def publish(tmp, path, ident: tuple, shared: bool = False) -> None:
    """Rename the temporary file ``tmp`` over ``path`` if ``tmp`` is still the regular
    file with (st_dev, st_ino) ``ident`` that was created; else InputError and nothing is
    renamed.  Should ``path`` not be that file after the rename (the name was swapped in
    the instant between check and rename), it is removed and InputError raised: the
    final name never ends up a symbolic link or someone else's file.

    ``shared``: ``path`` is an entry of a cache that other processes write and prune too
    (brdfgen.caches): another regular file under the name, or none, is then their entry
    for the same key (or their eviction) and is left alone; a link is still removed."""
    tmp, path = Path(tmp), Path(path)
    try:
        st = os.lstat(tmp)
    except OSError as exc:
        raise InputError(display_path(path), f"the temporary file {display_path(tmp.name)} "
                         f"vanished before it could be renamed ({exc.strerror})") from None
    if not stat.S_ISREG(st.st_mode) or (st.st_dev, st.st_ino) != tuple(ident):
        raise InputError(display_path(path), f"the temporary file {display_path(tmp.name)} "
                         "was replaced while it was written (by a link or another file); "
                         "nothing was renamed")
    os.replace(tmp, path)
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        if not shared:
            raise InputError(display_path(path), "the result was removed by another process "
                             "right after it was renamed") from None
        _fsync_dir(path.parent)
        return
    if shared and stat.S_ISREG(st.st_mode):
        _fsync_dir(path.parent)        # ours, or another process's entry for the same key
        return
    if not stat.S_ISREG(st.st_mode) or (st.st_dev, st.st_ino) != tuple(ident):
        with contextlib.suppress(OSError):
            os.unlink(path)
        raise InputError(display_path(path), "the temporary file was swapped during the "
                         "rename; the result was removed")
    _fsync_dir(path.parent)


def _fsync_dir(folder: Path) -> None:
    with contextlib.suppress(OSError):
        dfd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)


def _sync_same_file(tmp: Path, ident: tuple) -> None:
    """fsync ``tmp``, opened without following a link, if it is still the created file."""
    try:
        fd = os.open(tmp, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise InputError(display_path(tmp), "the temporary file was replaced by a "
                             "symbolic link while it was written; nothing was renamed") \
                from None
        raise
    try:
        st = os.fstat(fd)
        if (st.st_dev, st.st_ino) != tuple(ident):
            raise InputError(display_path(tmp), "the temporary file was replaced while it "
                             "was written; nothing was renamed")
        os.fsync(fd)
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path, suffix: str | None = None, shared: bool = False):
    """Yield a temporary path next to ``path``; on success fsync it and rename it over
    ``path``; on failure remove it.  ``suffix`` keeps an extension that writers need
    (the OpenEXR library picks nothing from it, but numpy's save appends .npy).  The
    temporary file is created exclusively (mkstemp: O_EXCL, O_NOFOLLOW, a random name)
    and must still be that file when it is renamed (:func:`publish`; ``shared``: a cache
    entry that other processes may replace or evict at the same time)."""
    path = Path(check_path(path, "path"))
    path.parent.mkdir(parents=True, exist_ok=True)
    suffix = path.suffix if suffix is None else suffix
    reserve = 1 + _MKSTEMP_RANDOM + _fs_len(suffix)
    stem = temp_stem(path.name, reserve, name_limit(path.parent))
    fd, tmp = tempfile.mkstemp(prefix=stem + ".", suffix=suffix, dir=path.parent)
    try:
        # mkstemp creates 0600 files; give the result the permissions open() would (umask)
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)
        st = os.fstat(fd)
        ident = (st.st_dev, st.st_ino)
    finally:
        os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        _sync_same_file(tmp, ident)
        publish(tmp, path, ident, shared)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()          # unlink removes a link itself, never what it points to
        raise


def atomic_write_bytes(path, data: bytes, shared: bool = False):
    """Write ``data`` to ``path`` atomically (``shared``: see :func:`atomic_path`)."""
    with atomic_path(path, shared=shared) as tmp:
        fd = os.open(tmp, os.O_WRONLY | os.O_TRUNC | os.O_NOFOLLOW | os.O_CLOEXEC)
        with open(fd, "wb") as f:
            f.write(data)
