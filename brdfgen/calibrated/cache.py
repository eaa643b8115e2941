"""The on-disk cache of calibrations, keyed by content (like the model LUTs',
brdfgen/lut/model.py).

A calibration is a pure function of the material's layers, the calibration settings, the
analytic model's options (and the LUTs they use), the code and the OpenCL device (float32
walks round differently on different devices).  :func:`calibration_key` hashes all of
them; the file is ``<cache>/calibration-<key>.npz``, written atomically, where ``<cache>``
is ``$BRDFGEN_CACHE_DIR/calibrations``, else ``$XDG_CACHE_HOME/brdfgen/calibrations``, else
``~/.cache/brdfgen/calibrations``.  Within a process calibrations are also kept in memory.
"""

from __future__ import annotations

import functools
import hashlib
import json
from pathlib import Path

from .._version import __version__

__all__ = ["cache_dir", "cache_path", "calibration_key", "code_digest"]


def cache_dir() -> Path:
    """The calibrations' folder, beside the model LUTs' (brdfgen/caches.py: under
    $BRDFGEN_CACHE_DIR, else $XDG_CACHE_HOME/brdfgen, else ~/.cache/brdfgen; bounded,
    least recently used calibrations evicted)."""
    from ..caches import cache_folder
    return cache_folder("calibrations")


def cache_path(key: str) -> Path:
    """Where the calibration with cache key ``key`` is kept."""
    return cache_dir() / f"calibration-{key}.npz"


@functools.lru_cache(maxsize=1)
def code_digest() -> str:
    """SHA-256 of the code a calibration's numbers come from besides the kernels: this
    package, the Monte Carlo driver, every twin in brdfgen/reference/ (the walks' tables
    and the analytic base's host tables: a residual is measured against the analytic
    model as these compute it) and the modules that build those host tables."""
    from .. import host_tables, montecarlo, refracted, statistical_cap
    h = hashlib.sha256(__version__.encode())
    files = sorted(Path(__file__).resolve().parent.glob("*.py"))
    files += [Path(m.__file__) for m in (montecarlo, refracted, statistical_cap, host_tables)]
    files += sorted((Path(__file__).resolve().parents[1] / "reference").glob("*.py"))
    for p in files:
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def _lut_identity(options) -> list:
    """Cache names of the model LUTs the options need (they carry their spec and code
    hash, brdfgen/lut/model.py)."""
    if not options.needs_luts:
        return []
    from ..lut.model import cache_path as lut_cache_path
    return [lut_cache_path(name).name for name in options.needs_luts]


def calibration_key(material, settings, options, device_name: str) -> str:
    """Content hash of everything a calibration depends on (hex SHA-256)."""
    from ..cl.runtime import kernels_digest
    doc = {"layers": material.to_dict()["layers"], "settings": settings.to_dict(),
           "options": options.to_dict(), "luts": _lut_identity(options),
           "device": device_name, "kernels": kernels_digest(), "code": code_digest()}
    return hashlib.sha256(json.dumps(doc, sort_keys=True, separators=(",", ":"))
                          .encode()).hexdigest()
