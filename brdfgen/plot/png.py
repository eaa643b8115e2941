"""PNG files of the plots, through Pillow (8-bit grey, grey + alpha, RGB, RGBA).

:func:`write_png` checks the pixel array, encodes it with Pillow and writes the file
atomically (brdfgen.io.atomic); :func:`read_png` decodes any PNG Pillow reads into the
same uint8 (H, W, C) layout, so the tests read back what they drew (or what VTK wrote).
"""

from __future__ import annotations

import io

import numpy as np

from ..errors import InputError

__all__ = ["encode_png", "decode_png", "write_png", "read_png"]

#: channels -> Pillow mode
_MODES = {1: "L", 2: "LA", 3: "RGB", 4: "RGBA"}


def encode_png(image, compression: int = 6) -> bytes:
    """PNG bytes of ``image``: uint8 (H, W) grey, (H, W, 2) grey + alpha, (H, W, 3) RGB or
    (H, W, 4) RGBA, rows top to bottom.  compression: zlib level 0-9."""
    from PIL import Image
    a = np.asarray(image)
    if a.dtype != np.uint8:
        raise InputError("image", f"PNG pixels must be uint8, got {a.dtype}")
    if a.ndim == 2:
        a = a[:, :, None]
    if a.ndim != 3 or a.shape[2] not in _MODES or a.shape[0] < 1 or a.shape[1] < 1:
        raise InputError("image", f"expected (H, W) or (H, W, 1|2|3|4), got {np.shape(image)}")
    c = a.shape[2]
    img = Image.fromarray(np.ascontiguousarray(a[:, :, 0] if c == 1 else a), _MODES[c])
    buf = io.BytesIO()
    img.save(buf, format="PNG", compress_level=int(compression))
    return buf.getvalue()


def write_png(path, image, compression: int = 6) -> None:
    """Write ``image`` (see :func:`encode_png`) to ``path`` atomically."""
    from ..io.atomic import atomic_write_bytes
    atomic_write_bytes(path, encode_png(image, compression))


def decode_png(data: bytes) -> np.ndarray:
    """uint8 pixels (H, W, C) of a PNG (C = 1 grey, 2 grey + alpha, 3 RGB, 4 RGBA; palette
    images become RGB(A), 16-bit ones are refused); InputError for anything else or a
    damaged file."""
    from PIL import Image, UnidentifiedImageError
    try:
        img = Image.open(io.BytesIO(data), formats=["PNG"])
        img.load()
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as exc:
        raise InputError("png", f"not a readable PNG file ({exc})") from None
    if img.mode == "P":
        img = img.convert("RGBA" if "transparency" in img.info else "RGB")
    if img.mode == "1":
        img = img.convert("L")
    if img.mode not in _MODES.values():
        raise InputError("png", f"unsupported PNG mode {img.mode!r}; 8-bit grey/RGB(A) only")
    a = np.asarray(img, np.uint8)
    return a[:, :, None] if a.ndim == 2 else a


def read_png(path) -> np.ndarray:
    """Pixels of the PNG file ``path``; see :func:`decode_png`."""
    with open(path, "rb") as f:
        return decode_png(f.read())
