"""brdfgen's MERL-like self-describing table binary (``.brdf4d``; docs/design.md §4).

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
import os
import struct
from pathlib import Path

import numpy as np

from ..errors import InputError
from .atomic import atomic_path
from .checks import MAX_JSON_BYTES, damaged, exact_product, open_regular, parse_json, \
    read_exact, read_into
from .dataset import SAMPLINGS, WARPS, Axis, Dataset, axis_values, check_name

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
#: Largest header a reader accepts: the fixed part, 8 axis records, 64 channel names and
#: MAX_JSON_BYTES of metadata, rounded up to ALIGN.
MAX_HEADER_BYTES = -(-(32 + MAX_AXES * 64 + MAX_CHANNELS * 8 + MAX_JSON_BYTES) // ALIGN) * ALIGN
#: Largest sum of axis sizes :func:`decode_header` accepts when it is not told the file's
#: size (the values of every axis are built from the header): 2^24 samples, 128 MiB.
MAX_AXIS_SAMPLES = 1 << 24


def _ascii(text: str, size: int, what: str) -> bytes:
    b = text.encode("ascii", "strict") if text.isascii() else None
    if b is None or len(b) > size or b"\x00" in b:
        raise InputError(what, f"{text!r} must be ASCII of at most {size} characters")
    return b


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


def decode_header(buf: bytes, file_size: int | None = None, path="file") -> dict:
    """Parse a header: {"header_bytes", "axes", "channels", "dtype", "meta", "n_cells"}.

    Every field is checked before it is used (a file is untrusted input): the sizes in
    exact integers against ``file_size`` (when given; the file must be exactly
    header + data) before any axis is built, else the axes' total length against
    :data:`MAX_AXIS_SAMPLES`.  Raises :class:`~brdfgen.errors.DamagedFileError` naming
    ``path``."""
    def bad(reason):
        return damaged(path, FORMAT, reason)
    if len(buf) < FIXED.size or buf[:8] != MAGIC:
        raise bad("bad magic (not a merl4d file)")
    magic, version, h, k, c, code, j = FIXED.unpack_from(buf, 0)
    if version != VERSION:
        raise bad(f"merl4d version {version} is not supported (this reader: {VERSION})")
    if code not in DTYPE_CODES:
        raise bad(f"dtype code {code} is not one of {sorted(DTYPE_CODES)}")
    if not 1 <= k <= MAX_AXES or not 1 <= c <= MAX_CHANNELS:
        raise bad(f"{k} axes and {c} channels; merl4d holds 1 to {MAX_AXES} axes and 1 to "
                  f"{MAX_CHANNELS} channels")
    if j > MAX_JSON_BYTES:
        raise bad(f"metadata of {j} bytes, more than the {MAX_JSON_BYTES} a reader accepts")
    need = FIXED.size + k * AXIS.size + c * CHANNEL.size + j
    if h < need or h % ALIGN or h > MAX_HEADER_BYTES:
        raise bad(f"header size {h} is not a multiple of {ALIGN} between the {need} bytes "
                  f"its records take and {MAX_HEADER_BYTES}")
    if len(buf) < need:
        raise bad(f"truncated header: {len(buf)} of {need} bytes")
    records, off = [], FIXED.size
    for i in range(k):
        name, n, lo, hi, warp, sampling, flags, reserved = AXIS.unpack_from(buf, off)
        off += AXIS.size
        records.append((_field(name, f"axis {i} name", bad), n, lo, hi,
                        _field(warp, f"axis {i} warp", bad),
                        _field(sampling, f"axis {i} sampling", bad), flags, reserved))
    channels = []
    for i in range(c):
        channels.append(_field(CHANNEL.unpack_from(buf, off)[0], f"channel {i} name", bad))
        off += CHANNEL.size
    if len(set(channels)) != len(channels):
        raise bad(f"channel names {channels} repeat a name")
    sizes = [r[1] for r in records]
    if min(sizes) < 1:
        raise bad(f"axis sizes {sizes}: every axis needs at least one sample")
    n_cells = exact_product(sizes)
    itemsize = DTYPE_CODES[code].itemsize
    if file_size is not None:
        want = h + c * n_cells * itemsize
        if file_size != want:
            raise bad(f"the header says {h} + {c} channels x {n_cells} cells x {itemsize} "
                      f"bytes = {want} bytes, the file is {file_size} (truncated or corrupt)")
    elif sum(sizes) > MAX_AXIS_SAMPLES:
        raise bad(f"axis sizes {sizes} exceed {MAX_AXIS_SAMPLES} samples in all")
    axes = [_axis(r, bad) for r in records]
    meta = parse_json(buf[off:off + j], path, FORMAT, "metadata")
    return {"header_bytes": h, "axes": axes, "channels": tuple(channels),
            "dtype": DTYPE_CODES[code], "meta": meta, "n_cells": n_cells}


def _field(raw: bytes, what: str, bad) -> str:
    """A NUL-padded ASCII name of a fixed-size record."""
    text = raw.rstrip(b"\x00")
    if b"\x00" in text or not text.isascii():
        raise bad(f"{what} {raw!r} is not NUL-padded ASCII")
    try:
        return check_name(text.decode("ascii"), what)
    except InputError:
        raise bad(f"{what} {raw!r} is not a printable name") from None


def _axis(record, bad) -> Axis:
    """The axis of one checked record (range finite, inside the warp's domain)."""
    name, n, lo, hi, warp, sampling, flags, reserved = record
    where = f"axis {name!r}"
    if warp not in WARPS or sampling not in SAMPLINGS:
        raise bad(f"{where}: warp {warp!r} / sampling {sampling!r} is not one of "
                  f"{', '.join(WARPS)} / {', '.join(SAMPLINGS)}")
    if flags & ~1 or reserved:
        raise bad(f"{where}: unknown flags {flags:#x} / reserved {reserved:#x}")
    if not (np.isfinite(lo) and np.isfinite(hi)) or (lo == hi and (n > 1 or flags & 1)):
        raise bad(f"{where}: range [{lo!r}, {hi!r}] is not finite or has zero length")
    if (warp == "sqrt" and min(lo, hi) < 0) or (warp == "log" and min(lo, hi) <= 0):
        raise bad(f"{where}: range [{lo!r}, {hi!r}] is outside the domain of the {warp} warp")
    with np.errstate(all="ignore"):
        axis = Axis.regular(name, lo, hi, int(n), warp=warp, sampling=sampling,
                            periodic=bool(flags & 1))
    if not np.all(np.isfinite(axis.values)):
        raise bad(f"{where}: range [{lo!r}, {hi!r}] gives non-finite samples")
    return axis


def read_header(f, path="file") -> dict:
    """The checked header (:func:`decode_header`) of the open merl4d file ``f``, read with
    every stated size compared to the file's size first."""
    size = os.fstat(f.fileno()).st_size
    f.seek(0)
    first = read_exact(f, min(size, FIXED.size), path, FORMAT, "fixed header")
    if len(first) < FIXED.size or first[:8] != MAGIC:
        raise damaged(path, FORMAT, f"bad magic or shorter than the {FIXED.size}-byte fixed "
                      f"header ({size} bytes)")
    h = header_length(first)
    if not FIXED.size <= h <= min(size, MAX_HEADER_BYTES):
        raise damaged(path, FORMAT, f"header size {h} is outside [{FIXED.size}, "
                      f"{min(size, MAX_HEADER_BYTES)}] (the file is {size} bytes)")
    rest = read_exact(f, h - FIXED.size, path, FORMAT, "header")
    return decode_header(first + rest, file_size=size, path=path)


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
    it; default: when it is larger than :data:`MMAP_THRESHOLD` bytes.  A file that is not
    a valid merl4d file raises :class:`~brdfgen.errors.DamagedFileError`."""
    path = Path(path)
    f, size = open_regular(path, FORMAT)
    with f:
        hdr = read_header(f, path)
        axes, channels, dtype = hdr["axes"], hdr["channels"], hdr["dtype"]
        h, n, c = hdr["header_bytes"], hdr["n_cells"], len(channels)
        shape = tuple(a.values.size for a in axes)
        nbytes = size - h
        if mmap is None:
            mmap = nbytes > MMAP_THRESHOLD
        if mmap:
            planes = np.memmap(f, dtype=dtype, mode="c", offset=h, shape=(c,) + shape)
            data = np.moveaxis(planes, 0, -1)
        else:
            # each plane read block by block into its channel: no second copy of the data
            f.seek(h)
            data = np.empty(shape + (c,), dtype.newbyteorder("="))
            rows = data.reshape(n, c)
            for k in range(c):
                read_into(f, rows[:, k], dtype, path, FORMAT)
    return Dataset(data.astype(dtype.newbyteorder("="), copy=False), axes, channels,
                   hdr["meta"])


def sniff(head: bytes) -> bool:
    return head[:8] == MAGIC
