"""brdfgen's MERL-like self-describing table binary (``.brdf4d``; DESIGN.md §4).

MERL's spirit — a small fixed header, then raw planar floats — made self-describing: a
magic string and version, every axis's size, range, warp, sampling and periodicity, the
dtype, the channel names and a JSON metadata block, then the channel planes at an offset
aligned to 64 bytes.  The byte layout is written down in ``docs/formats.md`` so another
program can read it without this code; the header comes first and every value's offset is
known from it, so a baker streams the data chunk by chunk (:func:`plane_segments`).

All integers and floats are little-endian.  Header (``H`` = header_bytes)::

    0    8  magic  b"\\x89BRDF4D\\n"   (PNG-style: a high-bit byte and a newline catch
                                       7-bit and text-mode transfers)
    8    4  uint32 version (1)
    12   4  uint32 header_bytes H     (offset of the data; a multiple of 64)
    16   4  uint32 n_axes K            (1..8)
    20   4  uint32 n_channels C        (1..64)
    24   4  uint32 dtype               (10 = float32, 11 = float64: RGL tensor_file codes)
    28   4  uint32 json_bytes J
    32   64·K axis records             (below)
    ..   8·C channel names             (ASCII, NUL-padded)
    ..   J   UTF-8 JSON metadata       (material, options, package version, table facts)
    ..       zero padding up to H
    H        C planes of N = n_0·…·n_{K−1} values; plane c, cell (i_0, …, i_{K−1}) at
             H + (c·N + flat)·itemsize, flat = C-order index (last axis fastest)

Axis record (64 bytes): name char[16] NUL-padded; size uint64; lo float64; hi float64;
warp char[8] (linear | sqrt | square | log); sampling char[8] (centers | nodes);
flags uint32 (bit 0: periodic over [lo, hi)); reserved uint32 = 0.  Sample coordinates:
u = W(lo) + (W(hi) − W(lo))·t with t = (i + ½)/n (centers) or i/(n − 1) (nodes),
x = W⁻¹(u), W(x) = x, √x, x², ln x.  The file is exactly H + C·N·itemsize bytes; shorter = truncated.
"""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np

from ..errors import InputError
from .atomic import atomic_path
from .dataset import SAMPLINGS, WARPS, Axis, Dataset, axis_values

FORMAT = "merl4d"
EXTENSIONS = (".brdf4d", ".merl4d")

MAGIC = b"\x89BRDF4D\n"
VERSION = 1
ALIGN = 64
FIXED = struct.Struct("<8sIIIIII")      # magic, version, H, K, C, dtype, J  (32 bytes)
AXIS = struct.Struct("<16sQdd8s8sII")   # 64 bytes
CHANNEL = struct.Struct("<8s")
DTYPE_CODES = {10: np.dtype("<f4"), 11: np.dtype("<f8")}
CODE_OF = {np.dtype("float32"): 10, np.dtype("float64"): 11}
MAX_AXES, MAX_CHANNELS = 8, 64
#: Files with more data than this are memory-mapped by :func:`read` instead of loaded.
MMAP_THRESHOLD = 256 << 20


def _ascii(text: str, size: int, what: str) -> bytes:
    b = text.encode("ascii", "strict") if text.isascii() else None
    if b is None or len(b) > size or b"\x00" in b:
        raise InputError(what, f"{text!r} must be ASCII of at most {size} characters")
    return b


def _text(raw: bytes) -> str:
    return raw.rstrip(b"\x00").decode("ascii")


def encode_header(axes, channels, dtype, meta: dict) -> bytes:
    """The header bytes (length H, a multiple of 64) of a table with these axes,
    channel names, dtype (float32 | float64) and JSON-able metadata."""
    dtype = np.dtype(dtype)
    if dtype not in CODE_OF:
        raise InputError("dtype", f"merl4d holds float32 or float64, got {dtype}")
    if not 1 <= len(axes) <= MAX_AXES:
        raise InputError("axes", f"merl4d holds 1 to {MAX_AXES} axes, got {len(axes)}")
    if not 1 <= len(channels) <= MAX_CHANNELS:
        raise InputError("channels", f"merl4d holds 1 to {MAX_CHANNELS} channels")
    body = b""
    for a in axes:
        check_regular(a)
        body += AXIS.pack(_ascii(a.name, 16, "axes.name"), a.values.size, a.range[0],
                          a.range[1], _ascii(a.warp, 8, "axes.warp"),
                          _ascii(a.sampling, 8, "axes.sampling"), int(bool(a.periodic)), 0)
    for c in channels:
        body += CHANNEL.pack(_ascii(c, 8, "channels"))
    js = json.dumps(meta, sort_keys=True, separators=(",", ":")).encode("utf-8")
    used = FIXED.size + len(body) + len(js)
    h = -(-used // ALIGN) * ALIGN
    fixed = FIXED.pack(MAGIC, VERSION, h, len(axes), len(channels), CODE_OF[dtype], len(js))
    return (fixed + body + js).ljust(h, b"\x00")


def check_regular(a: Axis) -> None:
    """merl4d stores an axis as (size, range, warp, sampling): its values must be what
    those give (:func:`brdfgen.io.dataset.axis_values`)."""
    if a.warp not in WARPS or a.sampling not in SAMPLINGS:
        raise InputError("axes", f"axis {a.name!r}: unknown warp/sampling {a.warp}/{a.sampling}")
    want = axis_values(a.range[0], a.range[1], a.values.size, a.warp, a.sampling)
    if not np.allclose(a.values, want, rtol=1e-12, atol=1e-15):
        raise InputError("axes", f"axis {a.name!r}: values are not the regular samples of "
                         f"its range, warp and sampling, which is all merl4d records")


def decode_header(buf: bytes) -> dict:
    """Parse a header: {"header_bytes", "axes", "channels", "dtype", "meta", "n_cells"}."""
    if len(buf) < FIXED.size or buf[:8] != MAGIC:
        raise InputError("file", "not a merl4d file (bad magic)")
    magic, version, h, k, c, code, j = FIXED.unpack_from(buf, 0)
    if version != VERSION:
        raise InputError("file", f"merl4d version {version} is not supported (this reader: "
                         f"{VERSION})")
    if code not in DTYPE_CODES or not 1 <= k <= MAX_AXES or not 1 <= c <= MAX_CHANNELS:
        raise InputError("file", "corrupt merl4d header")
    need = FIXED.size + k * AXIS.size + c * CHANNEL.size + j
    if len(buf) < need or h < need:
        raise InputError("file", "truncated merl4d header")
    axes, off = [], FIXED.size
    for _ in range(k):
        name, n, lo, hi, warp, sampling, flags, _r = AXIS.unpack_from(buf, off)
        off += AXIS.size
        axes.append(Axis.regular(_text(name), lo, hi, int(n), warp=_text(warp),
                                 sampling=_text(sampling), periodic=bool(flags & 1)))
    channels = []
    for _ in range(c):
        channels.append(_text(CHANNEL.unpack_from(buf, off)[0]))
        off += CHANNEL.size
    meta = json.loads(buf[off:off + j].decode("utf-8"))
    n_cells = int(np.prod([a.values.size for a in axes], dtype=np.int64))
    return {"header_bytes": h, "axes": axes, "channels": tuple(channels),
            "dtype": DTYPE_CODES[code], "meta": meta, "n_cells": n_cells}


def header_length(first_bytes: bytes) -> int:
    """H from the first 16 bytes of a file."""
    return FIXED.unpack_from(first_bytes.ljust(FIXED.size, b"\x00"), 0)[2]


def plane_segments(header_bytes: int, n_cells: int, start: int, planes, dtype):
    """(byte offset, little-endian array) pairs that put cells [start, start + len) of
    every channel plane in place."""
    dtype = np.dtype(dtype).newbyteorder("<")
    for c, plane in enumerate(planes):
        yield (header_bytes + (c * n_cells + start) * dtype.itemsize,
               np.ascontiguousarray(plane, dtype=dtype))


def file_size(header_bytes: int, n_cells: int, n_channels: int, dtype) -> int:
    return header_bytes + n_cells * n_channels * np.dtype(dtype).itemsize


def write(path, ds: Dataset, **_):
    """Write a dataset (float32 or float64, regular axes) as merl4d."""
    dtype = ds.data.dtype
    header = encode_header(ds.axes, ds.channels, dtype, ds.meta)
    n_cells = int(np.prod(ds.data.shape[:-1], dtype=np.int64))
    rows = ds.data.reshape(-1, ds.data.shape[-1])
    block = max(1, (64 << 20) // max(1, dtype.itemsize))   # bounded temporaries
    with atomic_path(path, suffix=Path(path).suffix or ".brdf4d") as tmp:
        with open(tmp, "wb") as f:
            f.write(header)
            for c in range(rows.shape[1]):
                for s in range(0, n_cells, block):
                    part = np.ascontiguousarray(rows[s:s + block, c], dtype.newbyteorder("<"))
                    f.write(part.tobytes())


def read(path, mmap: bool | None = None) -> Dataset:
    """Read a merl4d file.  mmap: memory-map the data (copy-on-write) instead of loading
    it; default: when it is larger than :data:`MMAP_THRESHOLD` bytes."""
    path = Path(path)
    with open(path, "rb") as f:
        first = f.read(FIXED.size)
        if first[:8] != MAGIC:
            raise InputError(str(path), "not a merl4d file (bad magic)")
        h = header_length(first)
        hdr = decode_header(first + f.read(h - FIXED.size))
    axes, channels, dtype = hdr["axes"], hdr["channels"], hdr["dtype"]
    n, c = hdr["n_cells"], len(channels)
    want = file_size(h, n, c, dtype)
    size = path.stat().st_size
    if size != want:
        raise InputError(str(path), f"merl4d data is {size - h} bytes, the header says "
                         f"{want - h} (truncated or corrupt file)")
    shape = tuple(a.values.size for a in axes)
    nbytes = want - h
    if mmap is None:
        mmap = nbytes > MMAP_THRESHOLD
    if mmap:
        planes = np.memmap(path, dtype=dtype, mode="c", offset=h, shape=(c,) + shape)
        data = np.moveaxis(planes, 0, -1)
    else:
        planes = np.fromfile(path, dtype=dtype, count=c * n, offset=h).reshape((c,) + shape)
        data = np.ascontiguousarray(np.moveaxis(planes, 0, -1))
    return Dataset(data.astype(dtype.newbyteorder("="), copy=False), axes, channels,
                   hdr["meta"])


def sniff(head: bytes) -> bool:
    return head[:8] == MAGIC
