"""What every reader checks before it trusts a file (docs/scenes.md, "Safety guarantees").

A file is untrusted input: any byte may be flipped, the file cut short or crafted.  The
readers of :mod:`brdfgen.io` therefore

- compare every size a header states with the file's real size, in exact integer
  arithmetic, *before* they allocate or read anything of that size, so what a reader
  holds is bounded by the file's size plus a fixed amount (the limits below); the one
  exception is a compressed OpenEXR image, whose decoded size is bounded by
  :data:`MAX_EXPANSION` times the file's size;
- parse JSON from at most :data:`MAX_JSON_BYTES` and check every field's type and range;
- raise one :class:`~brdfgen.errors.DamagedFileError` (an InputError) naming the file and
  what is wrong, never a traceback.
"""

from __future__ import annotations

import json
import os
import stat

from ..errors import DamagedFileError, InputError, display_path

__all__ = ["MAX_JSON_BYTES", "MAX_EXPANSION", "READ_BLOCK", "damaged", "open_regular",
           "read_exact", "read_into", "parse_json", "read_json_file", "exact_product"]

#: Largest JSON document a reader parses: a sidecar, the OpenEXR ``brdfgen`` attribute,
#: a merl4d header's metadata, a LUT header's comment block.  brdfgen writes a few KiB
#: (a 4D table's sidecar with all 540 axis values is ~20 KiB); 16 MiB is ~1000× that.
MAX_JSON_BYTES = 16 << 20
#: Largest ratio of decoded pixel bytes to file bytes an OpenEXR file may claim: deflate's
#: maximum compression ratio, 1032:1 (zlib technical details, "Maximum compression
#: factor"), which bounds ZIP (OpenEXR's default) and is above what RLE and PIZ reach.
MAX_EXPANSION = 1032
#: Bytes a reader holds at once besides the dataset it returns (the data is read into
#: the returned array block by block).
READ_BLOCK = 1 << 20


def damaged(path, fmt: str, reason: str) -> DamagedFileError:
    """The error a reader raises for a file that is not a valid ``fmt`` file."""
    return DamagedFileError(path, fmt, reason)


def open_regular(path, fmt: str, empty_ok: bool = False):
    """``(file object, size in bytes)`` of ``path`` opened for reading, refusing what is
    not a regular file (a folder, a FIFO that would block, a device) with an InputError
    and, unless ``empty_ok``, an empty file as damaged."""
    from .atomic import check_path
    check_path(path, "path")
    try:
        # O_NONBLOCK: opening a FIFO must not wait for a writer (it is refused below);
        # it changes nothing for a regular file
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except FileNotFoundError:
        raise InputError(display_path(path), "file not found") from None
    except IsADirectoryError:
        raise InputError(display_path(path), "is a folder, not a file") from None
    except PermissionError:
        raise InputError(display_path(path), "cannot be read (permission denied)") from None
    except OSError as exc:
        raise InputError(display_path(path), f"cannot be read ({exc.strerror})") from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        what = "is a folder, not a file" if stat.S_ISDIR(st.st_mode) else \
            "is not a regular file (a pipe, socket or device)"
        raise InputError(display_path(path), what)
    f = os.fdopen(fd, "rb")
    if st.st_size == 0 and not empty_ok:
        f.close()
        raise damaged(path, fmt, "the file is empty")
    return f, st.st_size


def read_exact(f, n: int, path, fmt: str, what: str) -> bytes:
    """Exactly ``n`` bytes from the current position of ``f``; ``n`` is checked against
    what is left of the file first, so a stated size is never allocated unchecked."""
    here = f.tell()
    left = os.fstat(f.fileno()).st_size - here
    if n < 0 or n > left:
        raise damaged(path, fmt, f"{what} of {n} bytes at offset {here}, but the file has "
                      f"{max(left, 0)} bytes left (truncated or corrupt)")
    data = f.read(n)
    if len(data) != n:
        raise damaged(path, fmt, f"{what}: read {len(data)} of {n} bytes (file changed "
                      "while being read)")
    return data


def read_into(f, out, dtype, path, fmt: str, decode=None) -> None:
    """Fill the 1-D array view ``out`` with ``out.size`` values of ``dtype`` read from
    the current position of ``f``, :data:`READ_BLOCK` bytes at a time (``decode(block,
    start)`` maps each block first), so no second copy of the data is ever held."""
    import numpy as np
    dtype = np.dtype(dtype)
    step = max(1, READ_BLOCK // dtype.itemsize)
    for start in range(0, out.size, step):
        n = min(step, out.size - start)
        block = np.frombuffer(read_exact(f, n * dtype.itemsize, path, fmt, "data"), dtype)
        out[start:start + n] = block if decode is None else decode(block, start)


def parse_json(raw: bytes, path, fmt: str, what: str, limit: int = MAX_JSON_BYTES) -> dict:
    """A JSON object from ``raw`` (UTF-8, at most ``limit`` bytes)."""
    if len(raw) > limit:
        raise damaged(path, fmt, f"{what} is {len(raw)} bytes, more than the {limit} a "
                      "brdfgen file holds")
    try:
        doc = json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise damaged(path, fmt, f"{what} is not UTF-8 ({exc.reason} at byte "
                      f"{exc.start})") from None
    except RecursionError:
        raise damaged(path, fmt, f"{what} is nested too deeply") from None
    except ValueError as exc:
        raise damaged(path, fmt, f"{what} is not JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise damaged(path, fmt, f"{what} is a JSON {type(doc).__name__}, not an object")
    return doc


def read_json_file(path, fmt: str, what: str, limit: int = MAX_JSON_BYTES,
                   owner=None) -> dict:
    """The JSON object in the file ``path`` (a sidecar), size-checked before reading.
    Errors name ``owner`` (the data file the sidecar belongs to) when given."""
    owner = path if owner is None else owner
    try:
        f, size = open_regular(path, fmt)
    except DamagedFileError as exc:
        raise damaged(owner, fmt, f"{what}: {exc.reason}") from None
    with f:
        if size > limit:
            raise damaged(owner, fmt, f"{what} is {size} bytes, more than the {limit} a "
                          "brdfgen file holds")
        raw = read_exact(f, size, owner, fmt, what)
    return parse_json(raw, owner, fmt, what, limit)


def exact_product(values) -> int:
    """The product of integers in Python's unbounded integers (numpy's int64 product
    wraps: 65536⁴ is 0)."""
    out = 1
    for v in values:
        out *= int(v)
    return out
