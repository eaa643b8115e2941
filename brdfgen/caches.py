"""brdfgen's on-disk caches: where they live, how large each may grow, and eviction.

Three caches sit under one folder ``<cache>`` -- ``$BRDFGEN_CACHE_DIR``, else
``$XDG_CACHE_HOME/brdfgen``, else ``~/.cache/brdfgen``:

- ``luts``: the model LUTs (brdfgen/lut/model.py),
- ``host-tables``: per-material host tables (brdfgen/host_tables.py),
- ``calibrations``: calibrations of the calibrated model (brdfgen/calibrated/cache.py).

Every key covers the code that computes an entry, so each code change leaves the old
entries behind; nothing would ever delete them.  So each cache folder is kept at most
:func:`cache_limit` bytes (``$BRDFGEN_CACHE_LIMIT``, default :data:`DEFAULT_LIMIT`): after
an entry is written, the least recently used entries of its folder are deleted until the
folder fits (the folder is listed again only when needed: :data:`RESCAN_SECONDS`).  "Used" is the file's modification time, set by the write and touched on
every read from disk (:func:`entry_used`) -- not the access time, which ``relatime`` and
``noatime`` mounts (the Linux default) do not update on every read.

An entry is a file and its sidecars (the names up to the first dot: ``fgd-<hash>.npy``
and ``fgd-<hash>.npy.json`` are one entry), written atomically (brdfgen/io/atomic.py), so
a reader sees a whole file or none.  Several processes may share a cache: eviction
tolerates files that vanish under it, and every reader treats a missing or half-deleted
entry as a miss and computes it again.  The entry just written is never evicted by its
own write, even when it alone exceeds the limit.  Temporary files of writes in progress
are left alone unless older than :data:`STALE_TEMP_SECONDS` (a writer that was killed).
"""

from __future__ import annotations

import contextlib
import os
import re
import threading
import time
from pathlib import Path

from .errors import InputError

__all__ = ["CACHE_NAMES", "LIMIT_ENV", "DEFAULT_LIMIT", "MIN_LIMIT", "MAX_LIMIT",
           "STALE_TEMP_SECONDS", "cache_root", "cache_folder", "cache_limit", "parse_size",
           "format_size", "entry_key", "entries", "entry_used", "entry_written", "prune",
           "cache_info", "clear"]

#: The cache folders under :func:`cache_root`.
CACHE_NAMES = ("luts", "host-tables", "calibrations")
#: Environment variable with the size limit of each cache folder.
LIMIT_ENV = "BRDFGEN_CACHE_LIMIT"
#: Default limit per cache folder: 2 GiB, well above what the default test suite and the
#: example scene write into empty caches (measured in docs/platform.md §4), so a warm CI
#: cache is not evicted in the middle of a run and a few code versions fit beside it.
DEFAULT_LIMIT = 2 << 30
#: Smallest limit accepted: 1 MiB (below it not even the smallest model LUT stays).
MIN_LIMIT = 1 << 20
#: Largest limit accepted: 1 PiB (a larger number is a typo, not a wish).
MAX_LIMIT = 1 << 50
#: A temporary file (brdfgen/io/atomic.py TEMP_PREFIX) older than this is left over from
#: a killed writer and is deleted by :func:`prune` (seconds; one day).
STALE_TEMP_SECONDS = 86400.0

_UNITS = {"": 1, "k": 1 << 10, "m": 1 << 20, "g": 1 << 30, "t": 1 << 40, "p": 1 << 50}
_SIZE = re.compile(r"^\s*([0-9]+(?:\.[0-9]*)?|\.[0-9]+)\s*([kmgtp]?)(?:i?b)?\s*$", re.I)


def cache_root() -> Path:
    """The folder holding every cache: $BRDFGEN_CACHE_DIR, else $XDG_CACHE_HOME/brdfgen,
    else ~/.cache/brdfgen."""
    root = os.environ.get("BRDFGEN_CACHE_DIR")
    if root:
        return Path(root)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "brdfgen"


def cache_folder(name: str) -> Path:
    """The folder of cache ``name`` (one of :data:`CACHE_NAMES`)."""
    if name not in CACHE_NAMES:
        raise InputError("cache", f"{name!r} is not a cache; choose one of "
                         f"{', '.join(CACHE_NAMES)}")
    return cache_root() / name


def parse_size(text: str, parameter: str = LIMIT_ENV) -> int:
    """Bytes from a size such as ``2G``, ``500M``, ``1.5GiB`` or ``1048576`` (binary
    units: K = 1024), or InputError naming ``parameter`` when it is not one or lies
    outside [MIN_LIMIT, MAX_LIMIT] (1 MiB to 1 PiB)."""
    m = _SIZE.match(str(text))
    if m is None:
        raise InputError(parameter, f"{text!r} is not a size; give bytes or a number with "
                         "K, M, G or T (binary units), e.g. 2G")
    size = int(float(m.group(1)) * _UNITS[m.group(2).lower()])
    if not MIN_LIMIT <= size <= MAX_LIMIT:
        raise InputError(parameter, f"{text!r} ({size} bytes) is outside the allowed range "
                         f"{format_size(MIN_LIMIT)} to {format_size(MAX_LIMIT)}")
    return size


def format_size(n: int) -> str:
    """``n`` bytes as text with a binary unit (``1.5 GiB``)."""
    for unit, scale in (("PiB", 1 << 50), ("TiB", 1 << 40), ("GiB", 1 << 30),
                        ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n} B"


def cache_limit() -> int:
    """The size limit of each cache folder in bytes: $BRDFGEN_CACHE_LIMIT (see
    :func:`parse_size`), else :data:`DEFAULT_LIMIT`."""
    text = os.environ.get(LIMIT_ENV)
    if text is None or not text.strip():
        return DEFAULT_LIMIT
    return parse_size(text)


def entry_key(name: str) -> str:
    """The entry a file of a cache folder belongs to: its name up to the first dot."""
    return name.partition(".")[0]


def _is_temp(name: str) -> bool:
    from .io.atomic import TEMP_PREFIX
    return name.startswith(TEMP_PREFIX)


def entries(folder) -> dict:
    """entry key -> (bytes, last use as a POSIX time, [paths]) of the entries in
    ``folder`` (empty when it does not exist); files that vanish while it looks are
    skipped."""
    out: dict = {}
    try:
        it = os.scandir(folder)
    except (FileNotFoundError, NotADirectoryError):
        return out
    with it:
        for e in it:
            if _is_temp(e.name):
                continue
            try:
                if not e.is_file(follow_symlinks=False):
                    continue
                st = e.stat(follow_symlinks=False)
            except FileNotFoundError:
                continue
            size, used, paths = out.get(entry_key(e.name), (0, 0.0, []))
            paths.append(Path(e.path))
            out[entry_key(e.name)] = (size + st.st_size, max(used, st.st_mtime), paths)
    return out


def entry_used(path) -> None:
    """Mark the cache file ``path`` as just used (its modification time := now), so
    eviction keeps it longest.  A read-only or vanished file is left as it is."""
    with contextlib.suppress(OSError):
        os.utime(path)


def _remove_stale_temps(folder: Path, now: float) -> None:
    with contextlib.suppress(OSError), os.scandir(folder) as it:
        for e in it:
            with contextlib.suppress(OSError):
                if _is_temp(e.name) and e.is_file(follow_symlinks=False) and \
                        now - e.stat(follow_symlinks=False).st_mtime > STALE_TEMP_SECONDS:
                    os.unlink(e.path)


def prune(folder, limit: int | None = None, keep: str | None = None) -> list:
    """Delete the least recently used entries of ``folder`` until it holds at most
    ``limit`` bytes (default :func:`cache_limit`); the entry ``keep`` (an
    :func:`entry_key`) is never deleted.  Returns the keys deleted, oldest first.  Safe
    against other processes reading, writing or pruning the same folder at once."""
    return _prune(folder, limit, keep)[0]


def _prune(folder, limit, keep):
    """:func:`prune`, and the bytes the folder holds after it."""
    limit = cache_limit() if limit is None else limit
    folder = Path(folder)
    _remove_stale_temps(folder, time.time())
    found = entries(folder)
    total = sum(size for size, _, _ in found.values())
    deleted = []
    # oldest first; equal times in name order, so the choice does not depend on listing order
    for key, (size, _, paths) in sorted(found.items(), key=lambda kv: (kv[1][1], kv[0])):
        if total <= limit:
            break
        if key == keep:
            continue
        for p in sorted(paths, key=lambda p: len(p.name), reverse=True):
            # sidecars (longer names) first: a reader finding the main file without its
            # sidecar treats it as damaged and computes it again, like a missing one
            with contextlib.suppress(FileNotFoundError):
                p.unlink()
        total -= size
        deleted.append(key)
    return deleted, total


#: A folder is listed (the cost of a prune: one stat per file, ~10⁴ files in a cache used
#: for months) at most once per RESCAN_SECONDS per process, unless the bytes this process
#: wrote since the last listing could take it over the limit: writes by other processes
#: are seen at the next listing, so a folder shared by k busy processes can exceed the
#: limit by what the others wrote within that time.
RESCAN_SECONDS = 60.0
_LISTED: dict = {}             # folder -> [bytes after the last prune, bytes written since, time]
_LISTED_LOCK = threading.Lock()


def entry_written(path, limit: int | None = None) -> list:
    """Call after writing the cache file ``path``: prunes its folder to the limit, keeping
    that entry (see :data:`RESCAN_SECONDS` for when the folder is listed again).  Returns
    the keys deleted.  A folder that cannot be listed or pruned (read-only, gone) is left
    as it is: pruning never fails the computation that wrote."""
    path = Path(path)
    limit = cache_limit() if limit is None else limit
    folder = path.parent
    try:
        size = os.stat(path).st_size
    except OSError:
        size = 0
    now = time.monotonic()
    with _LISTED_LOCK:
        state = _LISTED.get(folder)
        if state is not None:
            state[1] += size
            if now - state[2] < RESCAN_SECONDS and state[0] + state[1] <= limit:
                return []
    try:
        deleted, total = _prune(folder, limit, entry_key(path.name))
    except OSError:
        return []
    with _LISTED_LOCK:
        _LISTED[folder] = [total, 0, now]
    return deleted


def cache_info() -> list:
    """One dict per cache: name, path, entries, files, bytes, limit (bytes)."""
    limit = cache_limit()
    out = []
    for name in CACHE_NAMES:
        folder = cache_folder(name)
        found = entries(folder)
        out.append({"name": name, "path": folder, "entries": len(found),
                    "files": sum(len(p) for _, _, p in found.values()),
                    "bytes": sum(s for s, _, _ in found.values()), "limit": limit})
    return out


def clear(name: str | None = None) -> list:
    """Delete every entry of cache ``name`` (all caches when None), temporary files of
    writes in progress excepted.  Returns (name, entries deleted, bytes freed) per cache."""
    names = CACHE_NAMES if name is None else (cache_folder(name).name,)
    out = []
    for n in names:
        found = entries(cache_folder(n))
        for _, _, paths in found.values():
            for p in paths:
                with contextlib.suppress(FileNotFoundError):
                    p.unlink()
        out.append((n, len(found), sum(s for s, _, _ in found.values())))
    return out
