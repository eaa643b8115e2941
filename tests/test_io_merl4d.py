"""merl4d: round trips, the byte layout of docs/formats.md read by an independent parser
written here, chunked (streamed) writing, damaged files."""

import json
import math
import struct

import numpy as np
import pytest

from brdfgen.errors import InputError
from brdfgen.io import Axis, Dataset, merl4d, read, write


def _ds(dtype, rng, iso=False):
    axes = [Axis.regular("theta_h", 0.0, math.pi / 2, 7, warp="sqrt"),
            Axis.regular("phi_h", 0.0, math.pi, 5, periodic=True),
            Axis.regular("theta_d", 0.0, math.pi / 2, 4, sampling="nodes"),
            Axis.regular("phi_d", 0.0, 2 * math.pi, 6, periodic=True)]
    if iso:
        axes.pop(1)
    shape = tuple(a.values.size for a in axes) + (3,)
    data = rng.uniform(-1, 50, shape).astype(dtype)
    meta = {"material": {"name": "m", "layers": [{"type": "conductor", "ior": "Au"}]},
            "options": {"cosine": "view"}, "brdfgen_version": "0.1.0", "x": 0.1, "u": "π"}
    return Dataset(data, axes, ("R", "G", "B"), meta)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("iso", [False, True])
def test01_round_trip_identical(tmp_path, rng, dtype, iso):
    ds = _ds(dtype, rng, iso)
    write(tmp_path / "t.brdf4d", ds)
    for mmap in (False, True):
        back = merl4d.read(tmp_path / "t.brdf4d", mmap=mmap)
        assert back.data.dtype == np.dtype(dtype) and np.array_equal(back.data, ds.data)
        assert back.meta == ds.meta and back.channels == ds.channels
        for a, b in zip(ds.axes, back.axes):
            assert (a.name, a.warp, a.sampling, a.range, a.periodic) == (
                b.name, b.warp, b.sampling, b.range, b.periodic)
            assert np.array_equal(a.values, b.values)
    assert read(tmp_path / "t.brdf4d").meta == ds.meta       # dispatch by magic
    # a memory-mapped read is copy-on-write: the file does not change
    m = merl4d.read(tmp_path / "t.brdf4d", mmap=True)
    m.data[0, 0, 0] = 123.0
    assert np.array_equal(merl4d.read(tmp_path / "t.brdf4d").data, ds.data)


def independent_parse(path):
    """Read a merl4d file from the documented layout alone (docs/formats.md)."""
    raw = open(path, "rb").read()
    assert raw[:8] == b"\x89BRDF4D\n"
    version, h, k, c, code, j = struct.unpack_from("<6I", raw, 8)
    axes, off = [], 32
    for _ in range(k):
        name = raw[off:off + 16].rstrip(b"\0").decode()
        size, lo, hi = struct.unpack_from("<Qdd", raw, off + 16)
        warp = raw[off + 40:off + 48].rstrip(b"\0").decode()
        sampling = raw[off + 48:off + 56].rstrip(b"\0").decode()
        flags, reserved = struct.unpack_from("<II", raw, off + 56)
        axes.append(dict(name=name, size=size, lo=lo, hi=hi, warp=warp, sampling=sampling,
                         periodic=bool(flags & 1), reserved=reserved))
        off += 64
    channels = [raw[off + 8 * i:off + 8 * i + 8].rstrip(b"\0").decode() for i in range(c)]
    off += 8 * c
    meta = json.loads(raw[off:off + j])
    dtype = {10: "<f4", 11: "<f8"}[code]
    n = int(np.prod([a["size"] for a in axes]))
    assert len(raw) == h + c * n * np.dtype(dtype).itemsize
    planes = np.frombuffer(raw, dtype=dtype, offset=h).reshape(
        (c,) + tuple(a["size"] for a in axes))
    return dict(version=version, header_bytes=h, axes=axes, channels=channels, meta=meta,
                planes=planes, padding=raw[off + j:h])


def _coordinates(a):
    """Sample coordinates from (size, range, warp, sampling), as the documentation says."""
    fw = {"linear": lambda x: x, "sqrt": math.sqrt, "square": lambda x: x * x, "log": math.log}
    inv = {"linear": lambda u: u, "sqrt": lambda u: u * u, "square": math.sqrt, "log": math.exp}
    ulo, uhi = fw[a["warp"]](a["lo"]), fw[a["warp"]](a["hi"])
    n = a["size"]
    t = [(i + 0.5) / n for i in range(n)] if a["sampling"] == "centers" else \
        [i / (n - 1) for i in range(n)]
    return np.array([inv[a["warp"]](ulo + (uhi - ulo) * x) for x in t])


def test02_documented_layout(tmp_path, rng):
    ds = _ds(np.float32, rng)
    write(tmp_path / "t.brdf4d", ds)
    f = independent_parse(tmp_path / "t.brdf4d")
    assert f["version"] == 1 and f["header_bytes"] % 64 == 0
    assert f["padding"] == b"\0" * len(f["padding"])
    assert [a["name"] for a in f["axes"]] == ["theta_h", "phi_h", "theta_d", "phi_d"]
    assert [a["warp"] for a in f["axes"]] == ["sqrt", "linear", "linear", "linear"]
    assert [a["periodic"] for a in f["axes"]] == [False, True, False, True]
    assert all(a["reserved"] == 0 for a in f["axes"]) and f["channels"] == ["R", "G", "B"]
    assert f["meta"] == ds.meta
    for a, ref in zip(f["axes"], ds.axes):
        np.testing.assert_allclose(_coordinates(a), ref.values, rtol=1e-14, atol=1e-15)
    # planar: plane c is channel c in C order (last axis fastest)
    assert np.array_equal(np.moveaxis(f["planes"], 0, -1), ds.data)
    i = (3, 1, 2, 4)
    flat = ((i[0] * 5 + i[1]) * 4 + i[2]) * 6 + i[3]
    raw = (tmp_path / "t.brdf4d").read_bytes()
    n = 7 * 5 * 4 * 6
    g = struct.unpack_from("<f", raw, f["header_bytes"] + (1 * n + flat) * 4)[0]
    assert g == ds.data[i + (1,)]


def test03_streamed_chunks_in_any_order_write_the_same_file(tmp_path, rng):
    ds = _ds(np.float64, rng)
    write(tmp_path / "whole.brdf4d", ds)
    header = merl4d.encode_header(ds.axes, ds.channels, np.float64, ds.meta)
    n = ds.data[..., 0].size
    rows = ds.data.reshape(n, 3)
    size = merl4d.file_size(len(header), n, 3, np.float64)
    with open(tmp_path / "chunks.brdf4d", "wb") as fh:
        fh.write(header)
        fh.truncate(size)
        starts = list(range(0, n, 37))
        rng.shuffle(starts)
        for s in starts:
            planes = [rows[s:s + 37, c] for c in range(3)]
            for off, arr in merl4d.plane_segments(len(header), n, s, planes, np.float64):
                fh.seek(off)
                fh.write(arr.tobytes())
    assert (tmp_path / "chunks.brdf4d").read_bytes() == (tmp_path / "whole.brdf4d").read_bytes()


def test04_damaged_or_foreign_files(tmp_path, rng):
    ds = _ds(np.float32, rng)
    write(tmp_path / "t.brdf4d", ds)
    raw = (tmp_path / "t.brdf4d").read_bytes()
    (tmp_path / "short.brdf4d").write_bytes(raw[:-4])
    with pytest.raises(InputError, match="truncated or corrupt"):
        read(tmp_path / "short.brdf4d")
    (tmp_path / "v2.brdf4d").write_bytes(raw[:8] + struct.pack("<I", 2) + raw[12:])
    with pytest.raises(InputError, match="version 2 is not supported"):
        read(tmp_path / "v2.brdf4d")
    (tmp_path / "junk.brdf4d").write_bytes(b"MERL4D??" + raw[8:])
    with pytest.raises(InputError, match="bad magic"):
        merl4d.read(tmp_path / "junk.brdf4d")
    assert merl4d.sniff(raw[:64]) and not merl4d.sniff(raw[1:65])


def test05_writer_validates(tmp_path, rng):
    ds = _ds(np.float32, rng)
    irregular = Axis("theta_h", np.array([0.0, 0.1, 0.5, 0.6, 0.9, 1.2, 1.5]), range=(0, 1.5))
    bad = Dataset(ds.data, [irregular] + ds.axes[1:], ds.channels, ds.meta)
    with pytest.raises(InputError, match="values are not the regular samples"):
        write(tmp_path / "a.brdf4d", bad)
    with pytest.raises(InputError, match="float32 or float64"):
        write(tmp_path / "b.brdf4d", Dataset(ds.data.astype(np.float16), ds.axes, ds.channels))
    long = Dataset(ds.data, ds.axes, ("R", "G", "a_very_long_name"), ds.meta)
    with pytest.raises(InputError, match="at most 8 characters"):
        write(tmp_path / "c.brdf4d", long)
    assert not list(tmp_path.iterdir())
