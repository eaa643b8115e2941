"""LUT EXR files read the right way round by tools that know nothing of brdfgen: the
channels are named R, G(, B, A) in the order engines sample them (UE4/Karis and Filament
split-sum: R = scale, G = bias; Filament's multiscatter DFG: R = Fc-weighted bias,
G = total E), checked with OpenEXR's own API on the raw channels and with OpenImageIO
(its Python module and oiiotool, when installed); brdfgen.io.read still returns the
semantic names, also for files written before this naming."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from brdfgen import io
from brdfgen.lut import bake_lut


@pytest.fixture(scope="module")
def luts():
    return {name: bake_lut(name, resolution=res, samples=6)
            for name, res in (("dfg", (6, 7)), ("dfg_multiscatter", (6, 7)),
                              ("kulla_conty", (4, 5)))}


def _raw_channels(path):
    import OpenEXR
    with OpenEXR.File(str(path), separate_channels=True) as f:
        header = dict(f.header())
        pixels = {k: v.pixels.copy() for k, v in f.channels().items()}
    return header, pixels


@pytest.mark.parametrize("name,expect", [
    ("dfg", {"R": "scale", "G": "bias"}),
    ("dfg_multiscatter", {"R": "bias", "G": "E"}),
    ("kulla_conty", {"R": "E"}),
])
def test01_openexr_sees_engine_channel_order(tmp_path, luts, name, expect):
    ds = luts[name]
    path = tmp_path / f"{name}.exr"
    io.write(path, ds)
    header, pixels = _raw_channels(path)
    assert set(pixels) == set(expect)
    for exr_name, semantic in expect.items():
        want = ds.data[..., ds.channels.index(semantic)].astype(np.float32)
        np.testing.assert_array_equal(pixels[exr_name], want)
    assert header["brdfgen_channels"] == ", ".join(f"{k} = {v}" for k, v in expect.items())
    layout = json.loads(header["brdfgen"])["layout"]
    assert layout["channels"] == list(ds.channels)
    assert layout["exr_channels"] == list(expect)
    back = io.read(path)
    assert back.channels == ds.channels
    np.testing.assert_array_equal(back.data, ds.data.astype(np.float32))


def test02_files_with_semantic_channel_names_still_read(tmp_path, luts):
    """Files written before the R, G naming used the semantic names as EXR channels."""
    import OpenEXR
    ds = luts["dfg"]
    layout = ds.layout_json()
    layout["stored_dtype"] = "float32"
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage,
              "brdfgen": json.dumps({"format_version": 1, "layout": layout, "meta": ds.meta},
                                    sort_keys=True)}
    channels = {c: np.ascontiguousarray(ds.data[..., k].astype(np.float32))
                for k, c in enumerate(ds.channels)}
    with OpenEXR.File(header, channels) as f:
        f.write(str(tmp_path / "old.exr"))
    back = io.read(tmp_path / "old.exr")
    assert back.channels == ("scale", "bias")
    np.testing.assert_array_equal(back.data, ds.data.astype(np.float32))


def _oiiotool():
    found = shutil.which("oiiotool")
    local = Path(sys.executable).parent / "oiiotool"
    return found or (str(local) if local.is_file() else None)


def test03_openimageio_reads_r_as_scale(tmp_path, luts):
    oiio = pytest.importorskip("OpenImageIO", reason="OpenImageIO not installed (test extra)")
    ds = luts["dfg"]
    path = tmp_path / "dfg.exr"
    io.write(path, ds)
    inp = oiio.ImageInput.open(str(path))
    try:
        names = tuple(inp.spec().channelnames)
        pixels = inp.read_image(oiio.FLOAT)
    finally:
        inp.close()
    assert names == ("R", "G")
    # channel 0 is what a texture's .r / .x gives a shader
    np.testing.assert_array_equal(pixels[..., 0], ds.data[..., 0].astype(np.float32))
    np.testing.assert_array_equal(pixels[..., 1], ds.data[..., 1].astype(np.float32))


@pytest.mark.skipif(_oiiotool() is None, reason="oiiotool not installed")
def test04_oiiotool_conversion_keeps_r_scale_g_bias(tmp_path, luts):
    """The issue's check: `oiiotool dfg.exr -o dfg.tif` gives R = scale, G = bias."""
    oiio = pytest.importorskip("OpenImageIO")
    ds = luts["dfg"]
    io.write(tmp_path / "dfg.exr", ds)
    subprocess.run([_oiiotool(), str(tmp_path / "dfg.exr"), "-d", "float", "-o",
                    str(tmp_path / "dfg.tif")], check=True, capture_output=True)
    buf = oiio.ImageBuf(str(tmp_path / "dfg.tif"))
    assert tuple(buf.spec().channelnames) == ("R", "G")
    px = buf.get_pixels(oiio.FLOAT)
    np.testing.assert_array_equal(px[..., 0], ds.data[..., 0].astype(np.float32))
    np.testing.assert_array_equal(px[..., 1], ds.data[..., 1].astype(np.float32))
