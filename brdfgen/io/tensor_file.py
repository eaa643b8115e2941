"""The RGL ``tensor_file`` container (Dupuy & Jakob 2018's material database; the file
Mitsuba 3's ``TensorFile`` and pbrt-v4's ``Tensor`` classes read): named n-dimensional
arrays, little-endian.

Layout (docs/formats.md, "RGL .bsdf")::

    0   12  bytes   "tensor_file\\0"
    12   2  uint8   version major, minor = 1, 0 (pbrt-v4 accepts exactly 1.0)
    14   4  uint32  number of fields
    then per field:
        uint16 name length, the name (ASCII, no terminator), uint16 ndim, uint8 dtype,
        uint64 byte offset of the data from the start of the file, ndim × uint64 shape
    then the data of every field, C order, each starting at a multiple of ALIGN bytes.

dtype codes (pbrt-v4's ``Tensor::Type`` in src/pbrt/bxdfs.cpp, which the RGL files and
Mitsuba's struct types share): 1 uint8, 2 int8, 3 uint16, 4 int16, 5 uint32, 6 int32,
7 uint64, 8 int64, 9 float16, 10 float32, 11 float64.  Mitsuba memory-maps the file and
reads each field in place, so the data must be aligned to its item size; the writer
aligns every field to 64 bytes.

This module knows nothing about BRDFs; :mod:`brdfgen.io.rgl` gives the fields their
meaning.  It defines no ``FORMAT``: :func:`brdfgen.io.formats` skips it.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from ..errors import InputError
from .atomic import atomic_path
from .checks import damaged, exact_product, open_regular, read_exact, read_into

__all__ = ["MAGIC", "VERSION", "DTYPE_CODES", "write_tensor_file", "read_tensor_file",
           "read_tensor_header", "sniff"]

MAGIC = b"tensor_file\x00"
VERSION = (1, 0)
ALIGN = 64
DTYPE_CODES = {1: "<u1", 2: "<i1", 3: "<u2", 4: "<i2", 5: "<u4", 6: "<i4", 7: "<u8",
               8: "<i8", 9: "<f2", 10: "<f4", 11: "<f8"}
_CODE_OF = {np.dtype(v).newbyteorder("="): k for k, v in DTYPE_CODES.items()}
_FIXED = struct.Struct("<12sBBI")
#: Longest field table a reader parses (a .bsdf's is under 1 KiB; a name is at most 64 KiB).
MAX_HEADER_BYTES = 1 << 20
#: Most dimensions of a field a reader accepts (an RGL field has at most 5; numpy's
#: arrays at most 64).
MAX_NDIM = 32


def _code(name: str, a: np.ndarray) -> int:
    dt = a.dtype.newbyteorder("=")
    if dt not in _CODE_OF:
        raise InputError(f"fields.{name}", f"dtype {a.dtype} cannot be stored in a tensor "
                         "file (uint/int 8-64 bits, float16/32/64)")
    return _CODE_OF[dt]


def _header(fields: dict) -> tuple[bytes, list]:
    """Header bytes and the data offset of every field (in ``fields`` order)."""
    entries = []
    size = _FIXED.size
    for name, a in fields.items():
        raw = name.encode("ascii") if name.isascii() else b""
        if not raw or len(raw) > 0xFFFF:
            raise InputError("fields", f"field name {name!r} must be non-empty ASCII")
        if a.ndim > 0xFFFF:
            raise InputError(f"fields.{name}", "too many dimensions")
        entries.append((raw, a))
        size += 2 + len(raw) + 2 + 1 + 8 + 8 * a.ndim
    offsets, pos = [], -(-size // ALIGN) * ALIGN
    for _, a in entries:
        offsets.append(pos)
        pos = -(-(pos + a.nbytes) // ALIGN) * ALIGN
    out = bytearray(_FIXED.pack(MAGIC, VERSION[0], VERSION[1], len(entries)))
    for (raw, a), off in zip(entries, offsets):
        out += struct.pack("<H", len(raw)) + raw
        out += struct.pack("<HBQ", a.ndim, _code(raw.decode(), a), off)
        out += struct.pack(f"<{a.ndim}Q", *a.shape)
    return bytes(out), offsets


def write_tensor_file(path, fields: dict) -> int:
    """Write ``fields`` (name → array, in file order) atomically; returns the file size in
    bytes.  Arrays are stored C-contiguous, little-endian, in their own dtype."""
    arrays = {}
    for name, a in fields.items():
        a = np.asarray(a)
        arrays[name] = np.ascontiguousarray(a, dtype=a.dtype.newbyteorder("<"))
    head, offsets = _header(arrays)
    with atomic_path(path, suffix=Path(path).suffix or ".bsdf") as tmp:
        with open(tmp, "wb") as f:
            f.write(head)
            for a, off in zip(arrays.values(), offsets):
                f.write(b"\x00" * (off - f.tell()))
                f.write(a.tobytes())
            end = f.tell()
    return end


def read_tensor_header(buf: bytes) -> dict:
    """Parse the header: name → (dtype, offset, shape).  InputError on a malformed one."""
    if len(buf) < _FIXED.size or buf[:12] != MAGIC:
        raise InputError("file", "not a tensor file (bad magic; expected 'tensor_file')")
    _, major, minor, n = _FIXED.unpack_from(buf, 0)
    if (major, minor) != VERSION:
        raise InputError("file", f"tensor file version {major}.{minor}; this reader knows "
                         f"{VERSION[0]}.{VERSION[1]}")
    pos, out = _FIXED.size, {}
    try:
        for _ in range(n):
            (length,) = struct.unpack_from("<H", buf, pos)
            name = buf[pos + 2:pos + 2 + length].decode("ascii")
            pos += 2 + length
            ndim, code, offset = struct.unpack_from("<HBQ", buf, pos)
            pos += 11
            shape = struct.unpack_from(f"<{ndim}Q", buf, pos)
            pos += 8 * ndim
            if code not in DTYPE_CODES:
                raise InputError("file", f"field {name!r} has unknown dtype code {code}")
            out[name] = (np.dtype(DTYPE_CODES[code]), int(offset), tuple(int(s) for s in shape))
    except (struct.error, UnicodeDecodeError):
        raise InputError("file", "truncated or corrupt tensor file header") from None
    return out


def read_tensor_file(path, fmt: str = "tensor_file") -> dict:
    """name → array (native byte order, its own copy) of every field of a tensor file.
    The field table is read from at most :data:`MAX_HEADER_BYTES`, and every field's
    offset and size -- in exact integers, all fields together -- checked against the
    file's size before its array is allocated; each field is then read in blocks straight
    into it.  A file that is not valid raises DamagedFileError naming ``path`` (as
    ``fmt``)."""
    path = Path(path)
    f, size = open_regular(path, fmt)
    with f:
        head_bytes = read_exact(f, min(size, MAX_HEADER_BYTES), path, fmt, "field table")
        try:
            head = read_tensor_header(head_bytes)
        except InputError as exc:
            reason = str(exc).split(": ", 1)[-1]
            raise damaged(path, fmt, reason) from None
        total, out = 0, {}
        for name, (dt, off, shape) in head.items():
            if len(shape) > MAX_NDIM:
                raise damaged(path, fmt, f"field {name!r} has {len(shape)} dimensions; at "
                              f"most {MAX_NDIM} are read")
            nbytes = exact_product(shape) * dt.itemsize
            total += nbytes
            if off + nbytes > size or total > size:
                raise damaged(path, fmt, f"field {name!r} ({list(shape)} {dt}) at offset {off} "
                              f"runs past the end of the {size}-byte file, or overlaps the "
                              "others (truncated or corrupt)")
        for name, (dt, off, shape) in head.items():
            a = np.empty(exact_product(shape), dt.newbyteorder("="))
            f.seek(off)
            read_into(f, a, dt, path, fmt)
            out[name] = a.reshape(shape)
    return out


def sniff(head: bytes) -> bool:
    return head[:12] == MAGIC
