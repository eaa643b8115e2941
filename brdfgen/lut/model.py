"""The layered model's own LUTs (FGD, TIR): baked once per machine, then a cache read.

``model_lut(name)`` returns the LUT at its default spec.  The file is
``<cache>/<name>-<hash>.npy`` (+ its ``.npy.json`` sidecar with axes, metadata and the
SHA-256 of the data), written atomically; the hash covers the resolved spec and the LUT
code (kernels and rule), so a change of either bakes anew instead of reading stale data.
``<cache>`` is ``$BRDFGEN_CACHE_DIR/luts``, else ``$XDG_CACHE_HOME/brdfgen/luts``, else
``~/.cache/brdfgen/luts``.  Within a process the Dataset is also kept in memory.  A
cache folder that cannot be written (read-only, a file in its place, no space) is not an
error: the LUT is baked, kept in memory for this process and a BrdfgenWarning says so
once per folder; a damaged cache file is baked again.
"""

from __future__ import annotations

import os
import threading
import warnings
from pathlib import Path

from ..errors import InputError, display_path, external_stacklevel
from ..io import Dataset
from .bake import bake_spec, code_digest, resolve
from .catalog import MODEL_LUTS

__all__ = ["model_lut", "cache_dir", "cache_path"]

_MEMO: dict = {}
_LOCK = threading.Lock()
#: Cache paths that could not be written: their LUTs live in _MEMO only.
_UNCACHED: set = set()
#: Cache folders already warned about.
_WARNED: set = set()


def cache_dir() -> Path:
    root = os.environ.get("BRDFGEN_CACHE_DIR")
    if root:
        return Path(root) / "luts"
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "brdfgen" / "luts"


def cache_path(name: str, resolution=None, samples=None) -> Path:
    """Where model_lut keeps LUT ``name`` at this resolution and sample count."""
    spec = _model_spec(name, resolution, samples)
    return cache_dir() / f"{name}-{spec.hash(code_digest())}.npy"


def _model_spec(name, resolution, samples):
    if name not in MODEL_LUTS:
        raise InputError("name", f"{name!r} is not a model LUT; choose one of "
                         f"{', '.join(MODEL_LUTS)}")
    return resolve(name, resolution, samples)


def _read(path: Path, spec_hash: str):
    from ..io import read
    try:
        ds = read(path)
    except Exception:          # noqa: BLE001 - a damaged cache file is baked again
        return None
    return ds if ds.meta.get("spec_hash") == spec_hash else None


def model_lut(name: str, resolution=None, samples=None, device=None,
              progress=None) -> Dataset:
    """The model LUT ``name`` ("fgd" or "tir") as a float64 Dataset: from memory, else from
    the cache file, else baked (and cached).  resolution/samples override the defaults
    (tests use small ones); each setting has its own cache file."""
    from ..io import write
    spec = _model_spec(name, resolution, samples)
    spec_hash = spec.hash(code_digest())
    path = cache_dir() / f"{name}-{spec_hash}.npy"
    with _LOCK:
        ds = _MEMO.get(path)
        if ds is not None and (path in _UNCACHED or path.is_file()):
            return ds
        ds = _read(path, spec_hash) if path.is_file() else None
        if ds is None:
            ds = bake_spec(spec, device, progress)
            _store(path, ds, write)
        _MEMO[path] = ds
        return ds


def _store(path: Path, ds: Dataset, write) -> None:
    """Write ``ds`` to the cache; when the folder cannot be written, keep it in memory
    only and warn (once per folder) instead of failing the bake that needed it."""
    try:
        write(path, ds, format="npy")
    except OSError as exc:
        _UNCACHED.add(path)
        if path.parent not in _WARNED:
            _WARNED.add(path.parent)
            from ..material import BrdfgenWarning
            warnings.warn(f"the LUT cache {display_path(path.parent)} cannot be written "
                          f"({exc.strerror or exc}); model LUTs are baked and kept in memory "
                          "for this process only (set BRDFGEN_CACHE_DIR to a writable "
                          "folder)", BrdfgenWarning, stacklevel=external_stacklevel())
    else:
        _UNCACHED.discard(path)
