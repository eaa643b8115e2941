"""OpenEXR files for LUTs and table slices (docs/formats.md, OpenEXR).

Layout: a dataset (n0, …, nK, C) becomes one scanline image of width nK and height
n0·…·n(K−1) — 3D/4D data as 2D slices stacked vertically, row r = the C-order flat index
of the leading axes — with one channel per dataset channel, each written as its own
C-contiguous 2D array (the binding writes non-contiguous arrays wrongly and pads (H, W, 2)
arrays with a garbage third channel).  Everything else — axes with their values, warps and
sampling, channel names, dtype, metadata — is one JSON string attribute ``brdfgen``, since
the binding narrows float attributes to 32 bits and drops int lists.
Pixel types: float32 (FLOAT) or float16 (HALF); float64 data is stored as float32 and the
header says so.  Compression ZIP (default) or PIZ, both lossless.

Channel names: OpenEXR stores channels sorted by name, and generic readers (OpenImageIO,
engine texture importers) take ``R``, ``G``, ``B``, ``A`` as texture channels 0-3.  Up to
four dataset channels are therefore written as R, G, B, A in the dataset's order (a DFG LUT:
R = scale, G = bias, as UE4's and Filament's shaders read it; docs/luts.md §5 lists every
LUT); the semantic names stay in the layout JSON (``channels``, with ``exr_channels`` the
names in the file) and in the readable attribute ``brdfgen_channels``.  :func:`read`
returns the semantic names, also for files written before this naming (which used the
semantic names as EXR channel names).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from ..errors import InputError
from .atomic import atomic_path
from .checks import MAX_EXPANSION, MAX_JSON_BYTES, damaged, exact_product, open_regular, \
    parse_json
from .dataset import Dataset, layout_from_json

FORMAT = "exr"
EXTENSIONS = (".exr",)
ATTRIBUTE = "brdfgen"
#: The first four bytes of every OpenEXR file (the format's magic number 20000630).
MAGIC = b"\x76\x2f\x31\x01"
#: Compressions a reader accepts: the lossless ones whose ratio deflate's bound
#: (brdfgen.io.checks.MAX_EXPANSION) covers; brdfgen writes ZIP, PIZ or none.
READ_COMPRESSIONS = ("NO_COMPRESSION", "RLE_COMPRESSION", "ZIPS_COMPRESSION",
                     "ZIP_COMPRESSION", "PIZ_COMPRESSION")
#: stored dtype -> bytes per value in the file
STORED = {"float32": 4, "float16": 2}
#: What the binding raises for a file it cannot read.
_BINDING_ERRORS = (RuntimeError, ValueError, TypeError, IndexError, KeyError, OSError)
#: Texture channel names, in the order engines and image tools read them.
IMAGE_CHANNELS = ("R", "G", "B", "A")


def image_channels(channels) -> tuple:
    """The EXR channel names of a dataset's channels: R, G, B, A in order for up to four
    channels; more than four have no texture meaning and keep their own names."""
    channels = tuple(channels)
    return IMAGE_CHANNELS[:len(channels)] if len(channels) <= len(IMAGE_CHANNELS) else channels


def _compression(name: str):
    import OpenEXR
    table = {"zip": OpenEXR.ZIP_COMPRESSION, "piz": OpenEXR.PIZ_COMPRESSION,
             "none": OpenEXR.NO_COMPRESSION}
    if name not in table:
        raise InputError("compression", f"{name!r} is not one of {', '.join(table)} "
                         "(lossless only: LUTs are reference data)")
    return table[name]


def write(path, ds: Dataset, pixel_type: str = "float", compression: str = "zip", **_):
    import OpenEXR
    if pixel_type not in ("float", "half"):
        raise InputError("pixel_type", f"{pixel_type!r} is not one of float, half")
    dtype = np.float16 if pixel_type == "half" else np.float32
    data = ds.data
    width = data.shape[-2] if data.ndim >= 2 else 1
    height = int(np.prod(data.shape[:-2])) if data.ndim > 2 else 1
    flat = np.asarray(data, dtype).reshape(height, width, data.shape[-1])
    names = image_channels(ds.channels)
    channels = {name: np.ascontiguousarray(flat[:, :, c]) for c, name in enumerate(names)}
    layout = ds.layout_json()
    layout["exr_channels"] = list(names)
    layout["stored_dtype"] = np.dtype(dtype).name
    layout["image"] = {"width": width, "height": height,
                       "rows": "C-order flat index of the leading axes (slices stacked vertically)"}
    header = {"compression": _compression(compression), "type": OpenEXR.scanlineimage,
              ATTRIBUTE: json.dumps({"format_version": 1, "layout": layout, "meta": ds.meta},
                                    sort_keys=True),
              "brdfgen_channels": ", ".join(f"{e} = {c}" for e, c in zip(names, ds.channels))}
    with atomic_path(path, suffix=".exr") as tmp:
        with OpenEXR.File(header, dict(channels)) as f:
            f.write(str(tmp))


def sniff(head: bytes) -> bool:
    return head[:4] == MAGIC


@contextlib.contextmanager
def _library_messages():
    """Collect what the OpenEXR library prints while the block runs -- its C error
    handler writes to the process's stderr, the binding prints its warnings to
    sys.stdout -- into the list it yields, so a damaged file gives one error that carries
    the library's reason, not stray lines on the terminal."""
    got: list = []
    printed = io.StringIO()
    sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:
        saved = None
    with tempfile.TemporaryFile() as sink, contextlib.redirect_stdout(printed):
        if saved is not None:
            os.dup2(sink.fileno(), 2)
        try:
            yield got
        finally:
            if saved is not None:
                os.dup2(saved, 2)
                os.close(saved)
            sink.seek(0)
            for text in (sink.read(4096).decode("utf-8", "replace"), printed.getvalue()):
                if text.strip():
                    got.append(" ".join(text.split()))


def _open(path, header_only: bool):
    """(header dict, {channel: pixels}) of ``path`` as the binding reads it; its errors
    become DamagedFileError."""
    import OpenEXR
    error = None
    with _library_messages() as said:
        try:
            with OpenEXR.File(str(path), separate_channels=True, header_only=header_only) as f:
                # the binding empties both dicts when the file closes: take them inside
                header = dict(f.header())
                pixels = {} if header_only else {name: ch.pixels for name, ch in
                                                 f.channels().items()}
        except _BINDING_ERRORS as exc:
            error = exc
    # the binding reports a chunk it could not decode as a printed warning and goes on
    # with what it has: that is a damaged file too
    if error is None and not said:
        return header, pixels
    why = "; ".join(said) if said else f"{type(error).__name__}: {error}"
    raise damaged(path, FORMAT, f"the OpenEXR library cannot read it ({why})")


def _image_size(shape) -> tuple:
    """(width, height) of the image a dataset of this data shape is written as."""
    width = shape[-2] if len(shape) >= 2 else 1
    height = exact_product(shape[:-2]) if len(shape) > 2 else 1
    return width, height


def _layout(path, header: dict, size: int) -> tuple:
    """(axes, channels, the channels' names in the file, shape, stored dtype, doc) from a
    header, checked against the image the header describes and the file's size before
    any pixel is decoded."""
    import OpenEXR
    if header.get("type") != OpenEXR.scanlineimage:
        raise damaged(path, FORMAT, f"image type {header.get('type')}; brdfgen writes "
                      "single-part scanline images")
    compression = getattr(header.get("compression"), "name", str(header.get("compression")))
    if compression not in READ_COMPRESSIONS:
        raise damaged(path, FORMAT, f"compression {compression} is not one of the lossless "
                      f"ones brdfgen reads ({', '.join(READ_COMPRESSIONS)})")
    attr = header.get(ATTRIBUTE)
    if attr is None:
        raise damaged(path, FORMAT, f"no {ATTRIBUTE!r} attribute (not written by brdfgen)")
    if isinstance(attr, bytes) or not isinstance(attr, str):
        raise damaged(path, FORMAT, f"the {ATTRIBUTE!r} attribute is not a string")
    doc = parse_json(attr.encode("utf-8", "surrogateescape"), path, FORMAT,
                     f"the {ATTRIBUTE!r} attribute", MAX_JSON_BYTES)
    lay = doc.get("layout")
    try:
        axes, channels, shape = layout_from_json(lay)
    except InputError as exc:
        raise damaged(path, FORMAT, str(exc)) from None
    stored = lay.get("stored_dtype")
    if stored not in STORED:
        raise damaged(path, FORMAT, f"stored_dtype {stored!r} is not one of "
                      f"{', '.join(STORED)}")
    if not isinstance(doc.get("meta", {}), dict):
        raise damaged(path, FORMAT, "'meta' is not an object")
    try:
        (x0, y0), (x1, y1) = (tuple(int(v) for v in corner) for corner in header["dataWindow"])
        names = [ch.name for ch in header["channels"]]
        sampling = {(ch.xSampling, ch.ySampling) for ch in header["channels"]}
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise damaged(path, FORMAT, f"unreadable dataWindow or channel list ({exc})") from None
    width, height = x1 - x0 + 1, y1 - y0 + 1
    if (width, height) != _image_size(shape):
        raise damaged(path, FORMAT, f"the image is {width}x{height}, the layout {list(shape)} "
                      f"needs {'x'.join(map(str, _image_size(shape)))}")
    # files written before the R, G, B, A naming carry the semantic names as EXR channels
    stored_names = lay.get("exr_channels", list(channels))
    if not isinstance(stored_names, list) or len(stored_names) != len(channels) or \
            len(set(map(str, stored_names))) != len(channels) or \
            not all(isinstance(n, str) for n in stored_names):
        raise damaged(path, FORMAT, f"exr_channels {stored_names!r} does not name one "
                      f"channel per layout channel {list(channels)}")
    if sorted(names) != sorted(stored_names):
        raise damaged(path, FORMAT, f"the image has channels {sorted(names)}, the layout "
                      f"{sorted(stored_names)}")
    if sampling != {(1, 1)}:
        raise damaged(path, FORMAT, f"channel subsampling {sorted(sampling)}; brdfgen writes "
                      "every channel at full resolution")
    decoded = width * height * len(channels) * STORED[stored]
    if decoded > MAX_EXPANSION * size:
        raise damaged(path, FORMAT, f"{decoded} bytes of pixels in a {size}-byte file: more "
                      f"than the {MAX_EXPANSION}:1 any lossless compression reaches")
    return axes, channels, tuple(stored_names), shape, np.dtype(stored), doc


def read(path) -> Dataset:
    """Read a brdfgen OpenEXR file.  The header is read and checked first -- image size
    against the layout and the file's size, the channel set, pixel types -- and only then
    the pixels; a file that is not valid raises
    :class:`~brdfgen.errors.DamagedFileError`."""
    path = Path(path)
    f, size = open_regular(path, FORMAT)
    with f:
        if f.read(len(MAGIC)) != MAGIC:
            raise damaged(path, FORMAT, "bad magic (not an OpenEXR file)")
    header, _ = _open(path, header_only=True)
    axes, channels, names, shape, dtype, doc = _layout(path, header, size)
    width, height = _image_size(shape)
    _, pixels = _open(path, header_only=False)
    flat = np.empty((height, width, len(channels)), dtype)
    for c, name in enumerate(names):
        p = pixels.get(name)
        if not isinstance(p, np.ndarray) or p.shape != (height, width) or p.dtype != dtype:
            got = (p.shape, p.dtype) if isinstance(p, np.ndarray) else type(p).__name__
            raise damaged(path, FORMAT, f"channel {name!r} decodes to {got}, the header "
                          f"says ({height}, {width}) {dtype}")
        flat[:, :, c] = p
    del pixels
    return Dataset(flat.reshape(shape), axes, channels, doc.get("meta", {}))
