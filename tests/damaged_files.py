"""Valid small files of every brdfgen.io format, and the ways to damage them, shared by
tests/test_io_damaged.py (named cases) and tests/test_io_fuzz.py (hypothesis)."""

from __future__ import annotations

import json
import math
import struct
import tracemalloc
from pathlib import Path

import numpy as np

from brdfgen.io import Axis, Dataset, merl, write

#: format -> extension of the files made here
EXT = {"merl4d": ".brdf4d", "npy": ".npy", "exr": ".exr", "header": ".h", "merl": ".binary",
       "rgl": ".bsdf"}
#: formats with a JSON sidecar next to the file
SIDECAR = ("npy", "merl")


def small_dataset(dtype=np.float32, seed: int = 0) -> Dataset:
    """A 3-axis, 3-channel dataset with every warp and sampling brdfgen writes."""
    axes = [Axis.regular("theta_h", 0.0, 0.5 * math.pi, 5, warp="sqrt"),
            Axis.regular("alpha", 1e-3, 1.0, 4, warp="log", sampling="nodes"),
            Axis.regular("phi_d", 0.0, math.pi, 6, periodic=True)]
    data = np.random.default_rng(seed).random((5, 4, 6, 3)).astype(dtype)
    return Dataset(data, axes, ("R", "G", "B"), {"material": {"name": "t"}, "x": [1, 2.5]})


def merl_dataset(seed: int = 0) -> Dataset:
    data = np.random.default_rng(seed).random(merl.SHAPE + (3,)).astype(np.float32) * 0.3
    return Dataset(data, merl.merl_axes(), merl.CHANNELS, {"material": {"name": "m"}})


def rgl_fields(seed: int = 0) -> dict:
    """The fields of a small, structurally valid RGL .bsdf (brdfgen.io.rgl.check_fields),
    made without baking: 1 x 3 incident directions, 4 x 4 samples, RGB."""
    rng = np.random.default_rng(seed)
    f32 = lambda *shape: rng.random(shape).astype(np.float32)   # noqa: E731
    return {"description": np.frombuffer(b"test material", np.uint8).copy(),
            "jacobian": np.ones(1, np.uint8), "theta_i": np.float32([0.0, 0.5, 1.0]),
            "phi_i": np.float32([0.0]), "ndf": f32(8, 8), "sigma": f32(8, 8),
            "vndf": f32(1, 3, 8, 8), "luminance": f32(1, 3, 4, 4), "rgb": f32(1, 3, 3, 4, 4),
            "brdfgen": np.frombuffer(b'{"material": {"name": "t"}}', np.uint8).copy()}


def make_valid(folder: Path, fmt: str) -> Path:
    """Write a valid file of ``fmt`` (and its sidecar) into ``folder``; returns its path."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"valid{EXT[fmt]}"
    if fmt == "rgl":
        from brdfgen.io.tensor_file import write_tensor_file
        write_tensor_file(path, rgl_fields())
        return path
    ds = merl_dataset() if fmt == "merl" else small_dataset()
    write(path, ds, format=fmt)
    return path


def sidecar(path: Path) -> Path:
    return Path(str(path) + ".json")


def total_size(path: Path) -> int:
    """The file's bytes plus its sidecar's, when it has one."""
    side = sidecar(path)
    return path.stat().st_size + (side.stat().st_size if side.is_file() else 0)


# -- header fields of merl4d and npy, for "set to an extreme" mutations ----------------------

#: merl4d: (offset, struct format) of the fixed header's fields and of the first axis record
MERL4D_FIELDS = [(8, "<I"), (12, "<I"), (16, "<I"), (20, "<I"), (24, "<I"), (28, "<I"),
                 (32 + 16, "<Q"), (32 + 24, "<d"), (32 + 32, "<d"), (32 + 56, "<I"),
                 (32 + 60, "<I"), (32 + 64 + 16, "<Q"), (32 + 128 + 16, "<Q")]
#: npy: the header length (version 1.0)
NPY_FIELDS = [(8, "<H")]
#: RGL tensor file: the field count, then the first field's name length, ndim, dtype code,
#: offset and first dimension (its name, "description", is 11 bytes)
RGL_FIELDS = [(14, "<I"), (18, "<H"), (31, "<H"), (33, "<B"), (34, "<Q"), (42, "<Q")]
EXTREME_INTS = (0, 1, 2, 63, 64, 65, (1 << 16) - 1, (1 << 31) - 1, 1 << 31, (1 << 32) - 1,
                0xFFFFFFC0, 1 << 40, (1 << 63) - 1, 1 << 63, (1 << 64) - 1)
EXTREME_FLOATS = (0.0, -0.0, -1.0, 1e-300, 1e300, math.inf, -math.inf, math.nan)


def set_field(raw: bytearray, offset: int, fmt: str, value) -> None:
    """Write ``value`` into the header field at ``offset`` (clipped to what fits)."""
    size = struct.calcsize(fmt)
    if offset + size > len(raw):
        return
    if fmt.endswith("d"):
        value = float(value) if not isinstance(value, float) else value
    else:
        value = int(value) % (1 << (8 * size)) if not isinstance(value, float) else 0
    struct.pack_into(fmt, raw, offset, value)


def replace_in_json(raw: bytes, old: str, new: str) -> bytes:
    return raw.replace(old.encode(), new.encode(), 1)


def with_json(path: Path, edit) -> None:
    """Rewrite the JSON file ``path`` with ``edit(doc)`` applied."""
    doc = json.loads(path.read_text())
    edit(doc)
    path.write_text(json.dumps(doc))


# -- what a reader may return --------------------------------------------------------------

def assert_valid_dataset(ds) -> None:
    """A dataset a reader may return: shape matching axes and channels, finite axis
    values, printable unique channel names."""
    assert isinstance(ds, Dataset)
    assert ds.data.shape == tuple(a.values.size for a in ds.axes) + (len(ds.channels),)
    for a in ds.axes:
        assert a.values.ndim == 1 and a.values.size >= 1 and np.all(np.isfinite(a.values))
        assert isinstance(a.name, str) and a.name.isprintable()
    assert len(set(ds.channels)) == len(ds.channels)
    assert all(isinstance(c, str) and c.isprintable() for c in ds.channels)
    assert isinstance(ds.meta, dict)


def traced_peak(fn):
    """(result or exception, peak bytes allocated while ``fn`` ran, per tracemalloc)."""
    tracemalloc.start()
    try:
        try:
            out = fn()
        except Exception as exc:       # returned: the caller asserts on its type
            out = exc
        return out, tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
