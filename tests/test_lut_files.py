"""Baked LUTs round-trip bit-exactly through every reader (EXR float/half, npy, header),
metadata and axes included, and read back as datasets that sample by coordinates."""

import json

import numpy as np
import pytest

from brdfgen import io
from brdfgen.lut import bake_lut


def _same(a, b):
    assert a.data.dtype == b.data.dtype and a.data.shape == b.data.shape
    assert a.data.tobytes() == b.data.tobytes()
    assert a.channels == b.channels
    assert json.dumps(a.meta, sort_keys=True) == json.dumps(b.meta, sort_keys=True)
    for x, y in zip(a.axes, b.axes):
        assert (x.name, x.warp, x.sampling, x.range) == (y.name, y.warp, y.sampling, y.range)
        assert x.values.tobytes() == y.values.tobytes()


@pytest.fixture(scope="module")
def luts():
    return {
        "dfg32": bake_lut("dfg", resolution=(6, 7), samples=6),
        "dfg16": bake_lut("dfg", resolution=(6, 7), samples=6, dtype="float16",
                          row_order="top_down"),
        "tir64": bake_lut("tir", resolution=(5, 4, 3), samples=6),
        "fgd32": bake_lut("fgd", resolution=(3, 4, 5, 3), samples=6, dtype="float32"),
        "avg16": bake_lut("kulla_conty_avg", resolution=(9,), samples=6, dtype="float16"),
        "die16": bake_lut("kulla_conty_dielectric", resolution=(3, 4, 5), samples=6,
                          dtype="float16", side="exit"),
    }


@pytest.mark.parametrize("key,suffix,options", [
    ("dfg32", ".exr", {}), ("dfg32", ".exr", {"compression": "piz"}),
    ("dfg16", ".exr", {"pixel_type": "half"}), ("fgd32", ".exr", {}), ("die16", ".exr",
                                                                       {"pixel_type": "half"}),
    ("avg16", ".exr", {"pixel_type": "half"}),
    ("dfg32", ".npy", {}), ("tir64", ".npy", {}), ("fgd32", ".npy", {}), ("dfg16", ".npy", {}),
    ("dfg16", ".h", {}), ("dfg16", ".inc", {}), ("die16", ".hlsl", {}), ("avg16", ".glsl", {}),
])
def test01_round_trip(tmp_path, luts, key, suffix, options):
    ds = luts[key]
    path = tmp_path / f"{key}{suffix}"
    io.write(path, ds, **options)
    back = io.read(path)
    _same(ds, back)


def test02_read_back_samples_by_coordinates(tmp_path, luts):
    """A file read back interpolates like the baked dataset (what an engine-side check or
    the scene baker does with brdfgen.io.read)."""
    ds = luts["fgd32"]
    io.write(tmp_path / "fgd.exr", ds)
    back = io.read(tmp_path / "fgd.exr")
    rng = np.random.default_rng(1)
    coords = {a.name: rng.uniform(min(a.range), max(a.range), 200) for a in ds.axes}
    np.testing.assert_array_equal(back.sample(**coords), ds.sample(**coords))


def test03_float64_is_stored_as_float_in_exr(tmp_path, luts):
    ds = luts["tir64"]
    io.write(tmp_path / "tir.exr", ds)
    back = io.read(tmp_path / "tir.exr")
    assert back.data.dtype == np.float32
    np.testing.assert_array_equal(back.data, ds.data.astype(np.float32))
