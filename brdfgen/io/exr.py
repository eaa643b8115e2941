"""OpenEXR files for LUTs and table slices (formats-and-luts.md §3.1).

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

import json

import numpy as np

from ..errors import InputError
from .atomic import atomic_path
from .dataset import Axis, Dataset

FORMAT = "exr"
EXTENSIONS = (".exr",)
ATTRIBUTE = "brdfgen"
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


def read(path) -> Dataset:
    import OpenEXR
    # the binding empties both dicts when the file closes: copy inside the block
    with OpenEXR.File(str(path), separate_channels=True) as f:
        header = dict(f.header())
        pixels = {name: ch.pixels.copy() for name, ch in f.channels().items()}
    if ATTRIBUTE not in header:
        raise InputError(str(path), "not written by brdfgen (no 'brdfgen' attribute)")
    doc = json.loads(header[ATTRIBUTE])
    lay = doc["layout"]
    axes = [Axis.from_json(a) for a in lay["axes"]]
    shape = tuple(a.values.size for a in axes)
    # files written before the R, G, B, A naming carry the semantic names as EXR channels
    stored = lay.get("exr_channels", lay["channels"])
    data = np.stack([pixels[c] for c in stored], axis=-1).reshape(
        shape + (len(lay["channels"]),))
    return Dataset(data, axes, lay["channels"], doc["meta"])
