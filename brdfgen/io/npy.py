"""``.npy`` files: the array as numpy writes it, plus a JSON sidecar ``<file>.npy.json``
holding axes, channels and metadata, and the SHA-256 of the array bytes (so a sidecar that
does not belong to the data is detected instead of silently trusted)."""

from __future__ import annotations

import hashlib
import json
import warnings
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


def write(path, ds: Dataset, **_):
    data = np.ascontiguousarray(ds.data)
    doc = {"brdfgen_format": "npy", "format_version": 1, "layout": ds.layout_json(),
           "meta": ds.meta, "sha256": _digest(data)}
    atomic_write_bytes(sidecar(path), json.dumps(doc, indent=1, sort_keys=True).encode())
    with atomic_path(path, suffix=".npy") as tmp:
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


def read(path) -> Dataset:
    """Read an ``.npy`` file and its sidecar.  A file or sidecar that is not valid, or a
    sidecar that does not belong to the data, raises
    :class:`~brdfgen.errors.DamagedFileError`."""
    path = Path(path)
    f, size = open_regular(path, FORMAT)
    with f:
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
        f.seek(offset)
        flat = np.empty(n, dtype.newbyteorder("="))
        read_into(f, flat, dtype, path, FORMAT)
    data = flat.reshape(shape[::-1]).T if fortran else flat.reshape(shape)
    if doc.get("sha256") != _digest(data):
        raise damaged(path, FORMAT, f"sidecar {sc.name} does not match the data (interrupted "
                      "write or edited file)")
    return Dataset(data, axes, channels, meta)
