"""The layered model's own LUTs (FGD, TIR): baked once per machine, then a cache read --
the one source of the LUTs the model's kernels and twins read.

``model_lut(name)`` returns the LUT at its default spec as a Dataset; ``model_luts(options,
material)`` the packed arrays (kernels/lut_lookup.h layout) of those the options need, as
every evaluation takes them.  The file is
``<cache>/<name>-<hash>.npy`` (+ its ``.npy.json`` sidecar with axes, metadata and the
SHA-256 of the data), written atomically; the hash covers the resolved spec and the LUT
code (kernels and rule), so a change of either bakes anew instead of reading stale data.
``<cache>`` is ``$BRDFGEN_CACHE_DIR/luts``, else ``$XDG_CACHE_HOME/brdfgen/luts``, else
``~/.cache/brdfgen/luts``, kept within its size limit by brdfgen/caches.py (least
recently used LUTs evicted).  Within a process the Dataset is also kept in memory.  A
cache folder that cannot be written (read-only, a file in its place, no space) is not an
error: the LUT is baked, kept in memory for this process and a BrdfgenWarning says so
once per folder; a damaged cache file is baked again.
"""

from __future__ import annotations

import threading
import warnings
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..caches import entry_used, entry_written
from ..errors import InputError, display_path, external_stacklevel
from ..io import Dataset, read, write
from .bake import bake_spec, code_digest, resolve
from .catalog import MODEL_LUTS
from .device import pack_for_device

__all__ = ["model_lut", "model_luts", "packed_model_lut", "cache_dir", "cache_path"]

_MEMO: dict = {}
_LOCK = threading.Lock()
#: Cache paths that could not be written: their LUTs live in _MEMO only.
_UNCACHED: set = set()
#: Cache folders already warned about.
_WARNED: set = set()


def cache_dir() -> Path:
    """The model LUTs' folder (brdfgen/caches.py: bounded, least recently used evicted)."""
    from ..caches import cache_folder
    return cache_folder("luts")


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
    spec = _model_spec(name, resolution, samples)
    spec_hash = spec.hash(code_digest())
    path = cache_dir() / f"{name}-{spec_hash}.npy"
    with _LOCK:
        ds = _MEMO.get(path)
        if ds is not None:
            if path not in _UNCACHED and not path.is_file():
                # evicted (another process's prune, `brdfgen cache clear`): write the
                # copy in memory back rather than baking it again
                _store(path, ds)
            return ds
        ds = _read(path, spec_hash) if path.is_file() else None
        if ds is not None:
            entry_used(path)
        else:
            if progress is None:
                # the first use bakes for seconds inside whatever asked for the model
                from ..progress import Progress
                with Progress(None, f"baking model LUT {name} (once; cached in "
                              f"{cache_dir()})") as bar:
                    ds = bake_spec(spec, device, bar)
            else:
                ds = bake_spec(spec, device, progress)
            _store(path, ds)
        _MEMO[path] = ds
        return ds


def _store(path: Path, ds: Dataset) -> None:
    """Write ``ds`` to the cache; when the folder cannot be written, keep it in memory
    only and warn (once per folder) instead of failing the bake that needed it."""
    try:
        write(path, ds, format="npy", shared=True)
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
        entry_written(path)


@lru_cache(maxsize=None)
def packed_model_lut(name: str) -> np.ndarray:
    """The model LUT ``name`` at its default spec, packed for the device and the twins
    (:func:`brdfgen.lut.pack_for_device`), read-only; computed once per process.  A LUT of
    several channels (fgt, spread) is packed one channel after the other (read with
    lut_lookup.h lut_channel)."""
    ds = model_lut(name)
    packed = np.concatenate([pack_for_device(ds, ch) for ch in ds.channels])
    packed.setflags(write=False)
    return packed


def model_luts(options, material=None) -> dict:
    """name -> packed array of the LUTs ``options`` (a :class:`brdfgen.ModelOptions`)
    need (``options.needs_luts``); with ``material``, only those evaluating it needs
    (``options.luts_for(material)``: none where the recursion does not run)."""
    names = options.needs_luts if material is None else options.luts_for(material)
    return {name: packed_model_lut(name) for name in names}
