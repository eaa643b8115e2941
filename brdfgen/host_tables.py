"""Per-material host tables (computed by the float64 twins on the host, read by the
kernels), kept in memory and on disk.

The refracted lobes' direction cache, weight table and energy cap (brdfgen/refracted.py)
take 0.1 s (isotropic) to 3 s (anisotropic, three interfaces) per material in NumPy, and
every new process used to compute them again -- a CLI call, a docs example, each worker
of a distributed bake.  They are pure functions of the material's packed layers, the
option bits, the model LUTs and the code that computes them, so they are cached like the
model LUTs (brdfgen/lut/model.py): ``<cache>/host-tables/<kind>-<key>.npz``, ``<cache>``
being $BRDFGEN_CACHE_DIR, else $XDG_CACHE_HOME/brdfgen, else ~/.cache/brdfgen; the key is
the SHA-256 of the inputs and of the source of brdfgen/reference/ and the caller's module.
The folder is kept within its size limit, least recently used tables evicted
(brdfgen/caches.py); a table evicted under a reader is computed again.
A damaged or foreign file is computed again; a folder that cannot be written keeps the
tables in memory only (one warning per folder).
"""

from __future__ import annotations

import functools
import hashlib
import io
import threading
import warnings
from pathlib import Path

import numpy as np

from ._version import __version__

__all__ = ["cached_host_tables", "host_tables_dir", "HOST_TABLES_KEPT"]

#: Tables (of any kind) kept in memory per process, the most recently used.
HOST_TABLES_KEPT = 16
_MEMO: dict = {}
_LOCK = threading.Lock()
_WARNED: set = set()


def host_tables_dir() -> Path:
    """The host tables' folder, beside the model LUTs' (brdfgen/caches.py)."""
    from .caches import cache_folder
    return cache_folder("host-tables")


@functools.lru_cache(maxsize=None)
def _code_digest(module_file: str) -> str:
    """SHA-256 of the code host tables come from: the package version, every twin in
    brdfgen/reference/ and ``module_file`` (the caller's module)."""
    h = hashlib.sha256(__version__.encode())
    ref = Path(__file__).resolve().parent / "reference"
    for p in sorted(ref.glob("*.py")) + [Path(module_file).resolve()]:
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()


#: SHA-256 of read-only arrays by id (the array kept, so the id is not reused): the model
#: LUTs (9 MB for fgd) are the same read-only objects on every call
_ARRAY_DIGESTS: dict = {}


def _part_digest(part) -> bytes:
    if isinstance(part, np.ndarray):
        frozen = not part.flags.writeable
        hit = _ARRAY_DIGESTS.get(id(part)) if frozen else None
        if hit is not None and hit[0] is part:
            return hit[1]
        d = hashlib.sha256(str(part.dtype).encode() + repr(part.shape).encode() +
                           np.ascontiguousarray(part).tobytes()).digest()
        if frozen:
            if len(_ARRAY_DIGESTS) > 64:
                _ARRAY_DIGESTS.clear()
            _ARRAY_DIGESTS[id(part)] = (part, d)
        return d
    b = part if isinstance(part, bytes) else repr(part).encode()
    return hashlib.sha256(b).digest()


def _digest(kind: str, parts, module_file: str) -> str:
    h = hashlib.sha256(kind.encode())
    h.update(_code_digest(module_file).encode())
    for part in parts:
        h.update(_part_digest(part))
    return h.hexdigest()


def _read(path: Path, names) -> tuple | None:
    try:
        with np.load(path, allow_pickle=False) as z:
            if sorted(z.files) != sorted(names):
                return None
            arrays = tuple(np.asarray(z[n]) for n in names)
    except Exception:          # noqa: BLE001 - a damaged cache file is computed again
        return None
    if any(a.dtype != np.float64 for a in arrays):
        return None
    return arrays


def _store(path: Path, names, arrays) -> None:
    from .caches import entry_written
    from .errors import display_path, external_stacklevel
    from .io.atomic import atomic_write_bytes
    buf = io.BytesIO()
    np.savez(buf, **dict(zip(names, arrays)))
    try:
        atomic_write_bytes(path, buf.getvalue(), shared=True)
        entry_written(path)
    except OSError as exc:
        if path.parent not in _WARNED:
            _WARNED.add(path.parent)
            from .material import BrdfgenWarning
            warnings.warn(f"the host-table cache {display_path(path.parent)} cannot be "
                          f"written ({exc.strerror or exc}); tables are kept in memory for "
                          "this process only (set BRDFGEN_CACHE_DIR to a writable folder)",
                          BrdfgenWarning, stacklevel=external_stacklevel())


def cached_host_tables(kind: str, parts, names, compute, module_file: str) -> tuple:
    """The float64 arrays ``names`` of host tables ``kind`` for the inputs ``parts``
    (bytes, arrays or values with a stable repr): from memory, else from the cache file,
    else ``compute()`` (a tuple of arrays in the order of ``names``), cached.  The arrays
    returned are read-only.  module_file: the caller's ``__file__`` (its source is part of
    the key, with brdfgen/reference/)."""
    key = _digest(kind, parts, module_file)
    path = host_tables_dir() / f"{kind}-{key}.npz"
    with _LOCK:
        tables = _MEMO.pop(key, None)
        if tables is None:
            tables = _read(path, names) if path.is_file() else None
            if tables is not None:
                from .caches import entry_used
                entry_used(path)
            else:
                tables = tuple(np.asarray(a, np.float64) for a in compute())
                _store(path, names, tables)
            for a in tables:
                a.setflags(write=False)
        _MEMO[key] = tables
        while len(_MEMO) > HOST_TABLES_KEPT:
            _MEMO.pop(next(iter(_MEMO)))
    return tables
