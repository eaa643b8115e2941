"""A small PNG encoder and decoder (8-bit grey, grey + alpha, RGB, RGBA) on zlib.

brdfgen writes its plots without matplotlib or Pillow (neither is a dependency): the
encoder stores every row with filter type 0 and deflates the lot; the decoder reads any
non-interlaced 8-bit PNG of those colour types (all five row filters), so the tests can
read back what VTK or any other tool wrote as well.
"""

from __future__ import annotations

import struct
import zlib

import numpy as np

from ..errors import InputError

__all__ = ["encode_png", "decode_png", "write_png", "read_png"]

SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: channels -> PNG colour type
_COLOR_TYPE = {1: 0, 2: 4, 3: 2, 4: 6}
_CHANNELS = {v: k for k, v in _COLOR_TYPE.items()}


def _chunk(tag: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + tag + body + \
        struct.pack(">I", zlib.crc32(tag + body) & 0xFFFFFFFF)


def encode_png(image, compression: int = 6) -> bytes:
    """PNG bytes of ``image``: uint8 (H, W) grey, (H, W, 2) grey + alpha, (H, W, 3) RGB or
    (H, W, 4) RGBA, rows top to bottom."""
    a = np.asarray(image)
    if a.dtype != np.uint8:
        raise InputError("image", f"PNG pixels must be uint8, got {a.dtype}")
    if a.ndim == 2:
        a = a[:, :, None]
    if a.ndim != 3 or a.shape[2] not in _COLOR_TYPE or a.shape[0] < 1 or a.shape[1] < 1:
        raise InputError("image", f"expected (H, W) or (H, W, 1|2|3|4), got {np.shape(image)}")
    h, w, c = a.shape
    rows = np.zeros((h, 1 + w * c), np.uint8)      # leading 0: filter type "None"
    rows[:, 1:] = a.reshape(h, w * c)
    ihdr = struct.pack(">IIBBBBB", w, h, 8, _COLOR_TYPE[c], 0, 0, 0)
    return SIGNATURE + _chunk(b"IHDR", ihdr) + \
        _chunk(b"IDAT", zlib.compress(rows.tobytes(), compression)) + _chunk(b"IEND", b"")


def write_png(path, image, compression: int = 6) -> None:
    """Write ``image`` (see :func:`encode_png`) to ``path`` atomically."""
    from ..io.atomic import atomic_write_bytes
    atomic_write_bytes(path, encode_png(image, compression))


def _paeth(a, b, c):
    p = a + b - c
    pa, pb, pc = np.abs(p - a), np.abs(p - b), np.abs(p - c)
    return np.where((pa <= pb) & (pa <= pc), a, np.where(pb <= pc, b, c))


def decode_png(data: bytes) -> np.ndarray:
    """uint8 pixels (H, W, C) of a non-interlaced 8-bit PNG (C = 1, 2, 3 or 4); raises
    InputError for anything else or a damaged file (bad signature or CRC)."""
    if data[:8] != SIGNATURE:
        raise InputError("png", "not a PNG file (bad signature)")
    pos, idat, header = 8, [], None
    while pos + 8 <= len(data):
        n, tag = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        crc = struct.unpack(">I", data[pos + 8 + n:pos + 12 + n])[0]
        if zlib.crc32(tag + body) & 0xFFFFFFFF != crc:
            raise InputError("png", f"CRC mismatch in chunk {tag!r}")
        if tag == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif tag == b"IDAT":
            idat.append(body)
        elif tag == b"IEND":
            break
        pos += 12 + n
    if header is None:
        raise InputError("png", "no IHDR chunk")
    w, h, depth, ctype, _, _, interlace = header
    if depth != 8 or ctype not in _CHANNELS or interlace:
        raise InputError("png", f"unsupported PNG (bit depth {depth}, colour type {ctype}, "
                         f"interlace {interlace}); 8-bit grey/RGB(A) only")
    c = _CHANNELS[ctype]
    raw = np.frombuffer(zlib.decompress(b"".join(idat)), np.uint8).reshape(h, 1 + w * c)
    out = np.zeros((h, w * c), np.int64)
    prior = np.zeros(w * c, np.int64)
    for y in range(h):
        ftype, line = raw[y, 0], raw[y, 1:].astype(np.int64)
        if ftype == 0:
            cur = line
        elif ftype == 1:    # Sub: a running sum per channel
            cur = np.cumsum(line.reshape(w, c), axis=0).reshape(-1) % 256
        elif ftype == 2:    # Up
            cur = (line + prior) % 256
        elif ftype in (3, 4):   # Average, Paeth: sequential along the row
            cur = line.copy()
            for x in range(w):
                s = slice(x * c, (x + 1) * c)
                left = cur[(x - 1) * c:x * c] if x else np.zeros(c, np.int64)
                up = prior[s]
                if ftype == 3:
                    pred = (left + up) // 2
                else:
                    upleft = prior[(x - 1) * c:x * c] if x else np.zeros(c, np.int64)
                    pred = _paeth(left, up, upleft)
                cur[s] = (line[s] + pred) % 256
        else:
            raise InputError("png", f"bad row filter type {ftype}")
        out[y] = cur
        prior = cur
    return out.astype(np.uint8).reshape(h, w, c)


def read_png(path) -> np.ndarray:
    """Pixels of the PNG file ``path``; see :func:`decode_png`."""
    with open(path, "rb") as f:
        return decode_png(f.read())
