"""The fingerprint of a file brdfgen wrote — what a manifest records of it (docs/design.md
§6): the canonical hash of its decoded data and its summary statistics
(:func:`brdfgen.manifest.fingerprint`), or the SHA-256 of its bytes for a type
brdfgen.io does not read (an engine header).

A table being baked is fingerprinted while it is written
(:meth:`brdfgen.tables.bake.TableBake.fingerprint`); this module fingerprints files
already on disk: LUTs and copies before they are renamed into place, skip checks and
verification.  A merl4d or npy file is read in pieces (bounded memory, no memory map
whose pages would count in the process's resident set), each piece's pages dropped from
the page cache once read (a fingerprint reads every byte once); the others through
brdfgen.io.

:func:`read_existing` and :func:`fingerprint_existing` are the one place the scene
pipeline reads an output that is already on disk: whatever a reader raises for a
damaged file becomes an :class:`UnreadableOutput` (an InputError), which the planner
takes as "changed on disk" and ``brdfgen verify`` reports before going on.
"""

from __future__ import annotations

import hashlib
import os
import struct
import warnings
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io import formats, merl, merl4d, npy, read, rgl
from ..io.checks import exact_product, read_json_file
from ..io.dataset import Axis, Dataset
from ..manifest import FingerprintStream, fingerprint
from .journal import drop_cached_pages

__all__ = ["fingerprint_file", "read_quietly", "readable_by_io", "read_existing",
           "readable_shape",
           "fingerprint_existing", "UnreadableOutput", "READ_ERRORS", "PIECE_BYTES"]

#: Bytes of a merl4d file read at a time while it is fingerprinted.
PIECE_BYTES = 16 << 20
#: What the readers raise for a malformed file: InputError, and, where a reader does not
#: check a case yet, the exceptions numpy, OpenEXR, json and struct raise for it (an empty
#: or truncated EXR: RuntimeError; a truncated npy: EOFError or ValueError; a sidecar
#: without a key: KeyError; an unknown dtype name: TypeError).
READ_ERRORS = (InputError, OSError, ValueError, KeyError, TypeError, EOFError, RuntimeError,
               IndexError, struct.error, UserWarning)


class UnreadableOutput(InputError):
    """An output on disk that cannot be read as what it claims to be (damaged, truncated,
    edited): ``parameter`` is its path, the message what the reader said."""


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
        at = 0
        for block in iter(lambda: f.read(1 << 22), b""):
            h.update(block)
            drop_cached_pages(f.fileno(), at, len(block))
            at += len(block)
    return h.hexdigest()


def _merl4d_fingerprint(path: Path) -> tuple:
    """(data hash, summary, dataset) of a merl4d file, its planes read in pieces of at
    most PIECE_BYTES through the file (the values :func:`brdfgen.manifest.fingerprint`
    gives for ``merl4d.read(path)``; the reader checks the header and size)."""
    ds = merl4d.read(path, mmap=True)       # header and size checked; no page touched
    dtype = ds.data.dtype
    shape = ds.data.shape
    c = shape[-1]
    n = int(ds.data.size // c)
    with open(path, "rb") as f:
        h = merl4d.header_length(f.read(merl4d.FIXED.size))
        stream = FingerprintStream(shape, dtype, ds.channels, ds.axes)
        le = dtype.newbyteorder("<")
        step = max(1, PIECE_BYTES // (c * le.itemsize))
        try:
            for start in range(0, n, step):
                k = min(step, n - start)
                planes = []
                for ch in range(c):
                    at = h + (ch * n + start) * le.itemsize
                    raw = os.pread(f.fileno(), k * le.itemsize, at)
                    drop_cached_pages(f.fileno(), at, len(raw))
                    if len(raw) != k * le.itemsize:
                        raise InputError(str(path), "merl4d file shrank while it was read")
                    planes.append(np.frombuffer(raw, le))
                stream.add(planes)
            digest, stats = stream.result()
        finally:
            stream.close()
    return digest, stats, ds


def _npy_fingerprint(path: Path) -> tuple:
    """(data hash, summary, dataset) of a brdfgen npy file, read in pieces of at most
    PIECE_BYTES (the values :func:`brdfgen.manifest.fingerprint` gives for
    ``npy.read(path)``): header and size checked by numpy's memory map (no page read),
    the layout from the sidecar, and the sidecar's SHA-256 of the data checked as the
    reader checks it."""
    # header, size and sidecar checked by the reader's own checks (brdfgen/io/checks.py)
    lay = npy.read_layout(path)
    ds = Dataset(np.broadcast_to(np.zeros((), lay.dtype), lay.shape), lay.axes, lay.channels,
                 lay.meta)
    doc = {"sha256": lay.sha256}
    arr_dtype = lay.dtype
    dtype = lay.dtype.newbyteorder("=")
    c = lay.shape[-1]
    n = int(exact_product(lay.shape) // c)
    offset = lay.offset
    le = dtype.newbyteorder("<")
    stream = FingerprintStream(ds.data.shape, dtype, ds.channels, ds.axes)
    data_sha = hashlib.sha256()          # of the bytes as stored, as npy.read hashes them
    step = max(1, PIECE_BYTES // (c * le.itemsize))
    try:
        with open(path, "rb") as f:
            for start in range(0, n, step):
                k = min(step, n - start)
                size = k * c * le.itemsize
                at = offset + start * c * le.itemsize
                raw = os.pread(f.fileno(), size, at)
                drop_cached_pages(f.fileno(), at, len(raw))
                if len(raw) != size:
                    raise InputError(str(path), "npy file shrank while it was read")
                data_sha.update(raw)
                cells = np.frombuffer(raw, arr_dtype).reshape(k, c)
                stream.add([cells[:, j] for j in range(c)])
        digest, stats = stream.result()
    finally:
        stream.close()
    if doc.get("sha256") != data_sha.hexdigest():
        raise InputError(str(path), f"sidecar {path.name}.json does not match the data "
                         "(interrupted write or edited file)")
    return digest, stats, ds


def fingerprint_file(path) -> dict:
    """{data_hash, hash_of, summary, shape, channels, dtype} of a file brdfgen wrote: the
    canonical hash of its decoded data, or the SHA-256 of its bytes for a type brdfgen.io
    does not read (an engine header)."""
    path = Path(path)
    if not readable_by_io(path):
        return {"data_hash": _file_hash(path), "hash_of": "file bytes", "summary": None,
                "shape": None, "channels": None, "dtype": None}
    with open(path, "rb") as f:
        head = f.read(16)
    if merl4d.sniff(head):
        digest, stats, ds = _merl4d_fingerprint(path)
    elif path.name.lower().endswith(npy.EXTENSIONS) and head.startswith(b"\x93NUMPY"):
        digest, stats, ds = _npy_fingerprint(path)
    else:
        ds = read_quietly(path)
        digest, stats = fingerprint(ds)
    return {"data_hash": digest, "hash_of": "decoded data", "summary": stats,
            "shape": list(ds.data.shape), "channels": list(ds.channels),
            "dtype": ds.data.dtype.name}


def _unreadable(path, exc) -> UnreadableOutput:
    """One line saying what the reader found wrong with ``path``."""
    if isinstance(exc, InputError):
        what = str(exc)
        head = f"{path}: "
        what = what[len(head):] if what.startswith(head) else what
    elif isinstance(exc, OSError) and exc.strerror:
        what = exc.strerror
    else:
        what = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
    return UnreadableOutput(str(path), what)


def read_existing(path, mmap_merl4d: bool = False):
    """The dataset of an output already on disk (brdfgen.io.read, warnings as errors;
    merl4d memory-mapped with ``mmap_merl4d``: header and size checked, no page read);
    :class:`UnreadableOutput` for whatever the reader raises for a damaged file."""
    try:
        if mmap_merl4d:
            with open(path, "rb") as f:
                head = f.read(16)
            if merl4d.sniff(head):
                return merl4d.read(path, mmap=True)
        return read_quietly(path)
    except READ_ERRORS as exc:
        raise _unreadable(path, exc) from None


def _sidecar_doc(path: Path) -> dict:
    """The JSON object of the sidecar ``<path>.json`` (InputError when missing or not one)."""
    side = Path(str(path) + ".json")
    if not side.is_file():
        raise InputError(str(path), f"missing metadata sidecar {side.name}")
    # size-limited and checked as the readers read sidecars (brdfgen/io/checks.py)
    return read_json_file(side, "sidecar", f"sidecar {side.name}", owner=path)


def _npy_shape(path: Path) -> tuple:
    """The data shape of a brdfgen npy file: its header (and the file's size) checked
    against the sidecar's layout, the data not read."""
    return npy.read_layout(path).shape


def _merl_shape(path: Path) -> tuple:
    """The data shape of a MERL file: its header and size, and its sidecar's dtype when it
    has one, checked; the data not read."""
    with open(path, "rb") as f:
        head = f.read(merl.HEADER_BYTES)
    if head != merl.HEADER or path.stat().st_size != merl.FILE_SIZE:
        raise InputError(str(path), "not a MERL .binary of MERL's size (truncated?)")
    if Path(str(path) + ".json").exists():
        dtype = np.dtype(_sidecar_doc(path).get("dtype", "float64"))
        if dtype not in (np.float32, np.float64):
            raise InputError(str(path), f"MERL sidecar dtype {dtype} is not float32/float64")
    return merl.SHAPE + (len(merl.CHANNELS),)


def readable_shape(path) -> tuple:
    """The data shape of an output on disk, after the checks that say it is readable
    without reading its data — header, size and sidecar structure for merl4d, npy and
    MERL, header, field structure and size for an RGL .bsdf (their data is what the
    size/mtime check and the data hash vouch for) — or a full read for the others;
    :class:`UnreadableOutput` for a damaged file."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            head = f.read(16)
        if merl4d.sniff(head):
            return tuple(merl4d.read(path, mmap=True).data.shape)
        if merl.sniff(head) and path.name.lower().endswith(merl.EXTENSIONS):
            return _merl_shape(path)
        if path.name.lower().endswith(npy.EXTENSIONS):
            return _npy_shape(path)
        if rgl.sniff(head) and path.name.lower().endswith(rgl.EXTENSIONS):
            return rgl.data_shape(path)
        return tuple(read_quietly(path).data.shape)
    except READ_ERRORS as exc:
        raise _unreadable(path, exc) from None


def fingerprint_existing(path) -> dict:
    """:func:`fingerprint_file` of an output already on disk; :class:`UnreadableOutput`
    for whatever the reader raises for a damaged file."""
    try:
        return fingerprint_file(path)
    except READ_ERRORS as exc:
        raise _unreadable(path, exc) from None
