"""The fingerprint of a file brdfgen wrote — what a manifest records of it (docs/design.md
§6): the canonical hash of its decoded data and its summary statistics
(:func:`brdfgen.manifest.fingerprint`), or the SHA-256 of its bytes for a type
brdfgen.io does not read (an engine header).

Used by :meth:`brdfgen.tables.bake.TableBake.fingerprint` and by the scene pipeline for
LUTs, copies, skip checks and verification.
"""

from __future__ import annotations

import hashlib
import warnings
from pathlib import Path

from ..io import formats, read
from ..manifest import fingerprint

__all__ = ["fingerprint_file", "read_quietly", "readable_by_io"]


def read_quietly(path):
    """brdfgen.io.read with any warning (e.g. a MERL sidecar that does not match its
    file) turned into an error: a file that needs one is not what brdfgen wrote."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        return read(path)


def readable_by_io(path: Path) -> bool:
    """Whether brdfgen.io knows this file type (else it is hashed as bytes)."""
    with open(path, "rb") as f:
        head = f.read(64)
    for module in formats().values():
        sniff = getattr(module, "sniff", None)
        if (sniff is not None and sniff(head)) or path.name.lower().endswith(
                tuple(module.EXTENSIONS)):
            return True
    return False


def _file_hash(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 22), b""):
            h.update(block)
    return h.hexdigest()


def fingerprint_file(path) -> dict:
    """{data_hash, hash_of, summary, shape, channels, dtype} of a file brdfgen wrote: the
    canonical hash of its decoded data, or the SHA-256 of its bytes for a type brdfgen.io
    does not read (an engine header)."""
    path = Path(path)
    if not readable_by_io(path):
        return {"data_hash": _file_hash(path), "hash_of": "file bytes", "summary": None,
                "shape": None, "channels": None, "dtype": None}
    ds = read_quietly(path)
    digest, stats = fingerprint(ds)
    return {"data_hash": digest, "hash_of": "decoded data", "summary": stats,
            "shape": list(ds.data.shape), "channels": list(ds.channels),
            "dtype": ds.data.dtype.name}
