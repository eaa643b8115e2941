"""``.npy`` files: the array as numpy writes it, plus a JSON sidecar ``<file>.npy.json``
holding axes, channels and metadata, and the SHA-256 of the array bytes (so a sidecar that
does not belong to the data is detected instead of silently trusted)."""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from .atomic import atomic_path, atomic_write_bytes
from .checks import damaged, exact_product, open_regular, read_exact, read_into, \
    read_json_file
from .dataset import Dataset, layout_from_json

FORMAT = "npy"
EXTENSIONS = (".npy",)
MAGIC = b"\x93NUMPY"
#: Longest array header a reader parses (numpy's own default limit is 10000 characters;
#: brdfgen's headers are under 200 bytes).
MAX_ARRAY_HEADER = 10000
#: The dtypes brdfgen writes (little-endian floats).
DTYPES = ("<f2", "<f4", "<f8")


def sidecar(path) -> Path:
    return Path(str(path) + ".json")


def _digest(a: np.ndarray) -> str:
    # a view of the array's bytes: hashing a table does not copy it
    return hashlib.sha256(memoryview(np.ascontiguousarray(a)).cast("B")).hexdigest()


def write(path, ds: Dataset, shared: bool = False, **_):
    """``shared``: a cache entry other processes may replace or evict meanwhile
    (brdfgen.io.atomic.atomic_path)."""
    data = np.ascontiguousarray(ds.data)
    doc = {"brdfgen_format": "npy", "format_version": 1, "layout": ds.layout_json(),
           "meta": ds.meta, "sha256": _digest(data)}
    atomic_write_bytes(sidecar(path), json.dumps(doc, indent=1, sort_keys=True).encode(),
                       shared=shared)
    with atomic_path(path, suffix=".npy", shared=shared) as tmp:
        np.save(tmp, data, allow_pickle=False)


def sniff(head: bytes) -> bool:
    return head.startswith(MAGIC)


def _array_header(f, path) -> tuple:
    """(shape, fortran_order, dtype, data offset) of the open ``.npy`` file ``f``, the
    header's length checked before it is read and its fields before they are used."""
    f.seek(0)
    size = len(MAGIC) + 2
    magic = read_exact(f, size, path, FORMAT, "magic string")
    if magic[:len(MAGIC)] != MAGIC:
        raise damaged(path, FORMAT, "bad magic (not an .npy file)")
    version = (magic[6], magic[7])
    readers = {(1, 0): (2, np.lib.format.read_array_header_1_0),
               (2, 0): (4, np.lib.format.read_array_header_2_0)}
    if version not in readers:
        raise damaged(path, FORMAT, f"npy format version {version[0]}.{version[1]} (brdfgen "
                      "reads 1.0 and 2.0)")
    width, parse = readers[version]
    length = int.from_bytes(read_exact(f, width, path, FORMAT, "array header length"),
                            "little")
    if length > MAX_ARRAY_HEADER:
        raise damaged(path, FORMAT, f"array header of {length} bytes, more than "
                      f"{MAX_ARRAY_HEADER}")
    read_exact(f, length, path, FORMAT, "array header")      # checks it is all there
    f.seek(size)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            shape, fortran, dtype = parse(f, max_header_size=MAX_ARRAY_HEADER)
    except Exception as exc:       # noqa: BLE001 - numpy's parser of <= 10000 header bytes
        # (ast, tokenize, descr_to_dtype, warnings as errors): whatever it raises, the
        # header is not one numpy wrote
        raise damaged(path, FORMAT, f"bad array header ({type(exc).__name__}: {exc})") \
            from None
    if dtype.str not in DTYPES:
        raise damaged(path, FORMAT, f"dtype {dtype} is not one of the little-endian floats "
                      f"{', '.join(DTYPES)}")
    if len(shape) < 2 or min(shape) < 1:
        raise damaged(path, FORMAT, f"shape {shape}: a dataset has at least one axis and "
                      "the channels, each at least 1 long")
    return tuple(shape), fortran, dtype, f.tell()


@dataclass(frozen=True)
class NpyLayout:
    """What a checked ``.npy`` file and its sidecar say, before any data is read: the
    array's shape, Fortran order, dtype and data offset, the sidecar's axes, channels,
    metadata and SHA-256 of the data (:func:`read_layout`)."""

    shape: tuple
    fortran: bool
    dtype: np.dtype
    offset: int
    axes: list
    channels: tuple
    meta: dict
    sha256: object


def read_layout(path, f=None) -> NpyLayout:
    """The :class:`NpyLayout` of the ``.npy`` file ``path`` (open as ``f``, if given):
    its array header checked and its stated size compared with the file's, its sidecar
    read (size-limited) and checked against it; the data is not read.  A file that is
    not valid raises :class:`~brdfgen.errors.DamagedFileError`."""
    path = Path(path)
    if f is None:
        f, _ = open_regular(path, FORMAT)
        with f:
            return read_layout(path, f)
    size = os.fstat(f.fileno()).st_size
    if size == 0:
        raise damaged(path, FORMAT, "the file is empty")
    shape, fortran, dtype, offset = _array_header(f, path)
    n = exact_product(shape)
    want = offset + n * dtype.itemsize
    if size != want:
        raise damaged(path, FORMAT, f"the array header says {offset} + {n} values x "
                      f"{dtype.itemsize} bytes = {want} bytes, the file is {size} "
                      "(truncated or corrupt)")
    sc = sidecar(path)
    if not sc.is_file():
        raise damaged(path, FORMAT, f"missing metadata sidecar {sc.name}")
    doc = read_json_file(sc, FORMAT, f"sidecar {sc.name}", owner=path)
    try:
        axes, channels, lay_shape = layout_from_json(doc.get("layout"))
    except InputError as exc:
        raise damaged(path, FORMAT, f"sidecar {sc.name}: {exc}") from None
    if lay_shape != shape:
        raise damaged(path, FORMAT, f"sidecar {sc.name} describes shape {list(lay_shape)}, "
                      f"the array is {list(shape)}")
    meta = doc.get("meta", {})
    if not isinstance(meta, dict):
        raise damaged(path, FORMAT, f"sidecar {sc.name}: 'meta' is not an object")
    return NpyLayout(shape, fortran, dtype, offset, axes, channels, meta, doc.get("sha256"))


def read(path) -> Dataset:
    """Read an ``.npy`` file and its sidecar (:func:`read_layout`, then the data in
    blocks).  A file or sidecar that is not valid, or a sidecar that does not belong to
    the data, raises :class:`~brdfgen.errors.DamagedFileError`."""
    path = Path(path)
    f, _ = open_regular(path, FORMAT)
    with f:
        lay = read_layout(path, f)
        f.seek(lay.offset)
        flat = np.empty(exact_product(lay.shape), lay.dtype.newbyteorder("="))
        read_into(f, flat, lay.dtype, path, FORMAT)
    data = flat.reshape(lay.shape[::-1]).T if lay.fortran else flat.reshape(lay.shape)
    if lay.sha256 != _digest(data):
        raise damaged(path, FORMAT, f"sidecar {sidecar(path).name} does not match the data "
                      "(interrupted write or edited file)")
    return Dataset(data, lay.axes, lay.channels, lay.meta)
