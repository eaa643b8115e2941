"""MERL .binary: exactly the published layout (docs/formats.md, MERL), checked with an
independent reader written here from that description (not brdfgen's), round trips, the
sidecar, and lookups against direct evaluation."""

import json
import math
import struct

import numpy as np
import pytest

import brdfgen
from brdfgen import Material
from brdfgen.errors import InputError
from brdfgen.io import Dataset, merl, read, write
from brdfgen.tables import bake_table, sample_table, table_spec

RED_SCALE, GREEN_SCALE, BLUE_SCALE = 1.0 / 1500.0, 1.15 / 1500.0, 1.66 / 1500.0
N_TH, N_TD, N_PD = 90, 90, 180
ROUGH = Material.from_dict({"layers": [{"type": "conductor", "ior": "Au", "alpha": 0.25}]},
                           name="rough")


# -- an independent MERL reader, from the published layout ----------------------------------

def independent_read(path):
    """Header dims and the three float64 planes, straight from the bytes."""
    raw = open(path, "rb").read()
    dims = struct.unpack("<3i", raw[:12])
    n = dims[0] * dims[1] * dims[2]
    planes = np.frombuffer(raw, dtype="<f8", offset=12, count=3 * n).reshape(3, n)
    return dims, planes, len(raw)


def rotate_vector(v, axis, angle):
    """Rodrigues' rotation, as BRDFRead.cpp's rotate_vector."""
    axis = np.asarray(axis, float)
    c, s = math.cos(angle), math.sin(angle)
    return v * c + axis * np.dot(axis, v) * (1 - c) + np.cross(axis, v) * s


def std_coords_to_half_diff(theta_in, phi_in, theta_out, phi_out):
    wi = np.array([math.sin(theta_in) * math.cos(phi_in), math.sin(theta_in) * math.sin(phi_in),
                   math.cos(theta_in)])
    wo = np.array([math.sin(theta_out) * math.cos(phi_out),
                   math.sin(theta_out) * math.sin(phi_out), math.cos(theta_out)])
    h = (wi + wo) / np.linalg.norm(wi + wo)
    theta_half = math.acos(h[2])
    phi_half = math.atan2(h[1], h[0])
    temp = rotate_vector(wi, [0, 0, 1], -phi_half)
    diff = rotate_vector(temp, [0, 1, 0], -theta_half)
    return theta_half, math.acos(max(-1.0, min(1.0, diff[2]))), math.atan2(diff[1], diff[0])


def lookup(planes, theta_in, phi_in, theta_out, phi_out):
    """lookup_brdf_val: nearest bin, sqrt-warped θh, φd < 0 folded by +π, scales applied."""
    th, td, pd = std_coords_to_half_diff(theta_in, phi_in, theta_out, phi_out)
    j = 0 if th <= 0 else min(max(int(math.sqrt(th / (math.pi / 2)) * N_TH), 0), N_TH - 1)
    k = min(max(int(td / (math.pi / 2) * N_TD), 0), N_TD - 1)
    if pd < 0:
        pd += math.pi
    i = min(max(int(pd / math.pi * N_PD), 0), N_PD - 1)
    ind = i + k * N_PD + j * N_PD * N_TD
    return (planes[0, ind] * RED_SCALE, planes[1, ind] * GREEN_SCALE,
            planes[2, ind] * BLUE_SCALE), (j, k, i)


def bin_centre_pair(j, k, i, phi_h, fold_negative):
    """(θi, φi, θo, φo) of the centre of bin (j, k, i), built by rotating d back to the
    surface frame (the inverse of std_coords_to_half_diff)."""
    th = ((j + 0.5) / N_TH) ** 2 * math.pi / 2
    td = (k + 0.5) * math.pi / 180
    pd = (i + 0.5) * math.pi / 180 - (math.pi if fold_negative else 0.0)
    d = np.array([math.sin(td) * math.cos(pd), math.sin(td) * math.sin(pd), math.cos(td)])
    wi = rotate_vector(rotate_vector(d, [0, 1, 0], th), [0, 0, 1], phi_h)
    h = np.array([math.sin(th) * math.cos(phi_h), math.sin(th) * math.sin(phi_h), math.cos(th)])
    wo = 2 * np.dot(wi, h) * h - wi
    return wi, wo


def spherical(w):
    return math.acos(max(-1.0, min(1.0, w[2]))), math.atan2(w[1], w[0])


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    p = tmp_path_factory.mktemp("merl") / "rough.binary"
    bake_table(ROUGH, table_spec(ROUGH, format="merl"), p, "merl", progress=False)
    return p


def test01_published_layout(baked):
    dims, planes, size = independent_read(baked)
    assert dims == (90, 90, 180) and size == 34_992_012 == merl.FILE_SIZE
    assert baked.read_bytes()[:12] == bytes.fromhex("5a0000005a000000b4000000")
    # negative = no value: exactly the bins whose centre pair has a direction below the
    # horizon (about a quarter, as in the measured MERL files' mask)
    invalid = planes[0] < 0
    assert np.array_equal(invalid, planes[1] < 0) and np.array_equal(invalid, planes[2] < 0)
    assert np.all(planes[:, invalid] == -1.0) and 0.15 < invalid.mean() < 0.35
    assert np.all(np.isfinite(planes))


def test02_independent_lookup_matches_direct_evaluation(baked, rng):
    _, planes, _ = independent_read(baked)
    ds = read(baked)
    checked = 0
    while checked < 300:
        j, k, i = rng.integers(0, 90), rng.integers(0, 90), rng.integers(0, 180)
        fold = bool(rng.integers(0, 2))                 # half the pairs have φd < 0
        wi, wo = bin_centre_pair(j, k, i, rng.uniform(-math.pi, math.pi), fold)
        if wi[2] < 0.02 or wo[2] < 0.02:
            continue
        ti, pi = spherical(wi)
        to, po = spherical(wo)
        value, bins = lookup(planes, ti, pi, to, po)
        assert bins == (j, k, i)                        # the forward mapping finds the bin
        f = brdfgen.evaluate(ROUGH, wi, wo, precision="float64")
        np.testing.assert_allclose(value, f, rtol=2e-5)
        # brdfgen's reader and nearest lookup agree with the independent one
        np.testing.assert_allclose(ds.data[j, k, i], value, rtol=1e-6)
        near = sample_table(ds, wi, wo, method="nearest")
        np.testing.assert_allclose(near, value, rtol=1e-6)
        checked += 1


def test03_random_directions_nearest_lookup_agrees(baked, rng):
    """Off-centre directions: brdfgen's nearest lookup (warp inverted, folds applied)
    picks MERL's bin wherever that bin holds a value."""
    _, planes, _ = independent_read(baked)
    ds = read(baked)
    n = 0
    for _ in range(400):
        ti, to = rng.uniform(0.0, 1.5, 2)
        pi, po = rng.uniform(-math.pi, math.pi, 2)
        value, _ = lookup(planes, ti, pi, to, po)
        if value[0] < 0:
            continue
        wi = np.array([math.sin(ti) * math.cos(pi), math.sin(ti) * math.sin(pi), math.cos(ti)])
        wo = np.array([math.sin(to) * math.cos(po), math.sin(to) * math.sin(po), math.cos(to)])
        np.testing.assert_allclose(sample_table(ds, wi, wo, method="nearest"), value, rtol=1e-6)
        n += 1
    assert n > 250


def _merl_dataset(dtype, rng, meta=None):
    data = (10.0 ** rng.uniform(-4, 3, merl.SHAPE + (3,))).astype(dtype)
    data[rng.random(merl.SHAPE) < 0.2] = -1.0
    return Dataset(data, merl.merl_axes(), ("R", "G", "B"),
                   meta or {"material": {"name": "x"}, "note": "π", "x": 0.1})


def test04_round_trip_float32_is_exact(tmp_path, rng):
    ds = _merl_dataset(np.float32, rng)
    write(tmp_path / "a.binary", ds)
    back = read(tmp_path / "a.binary")
    assert back.data.dtype == np.float32 and np.array_equal(back.data, ds.data)
    assert back.meta == ds.meta and back.channels == ds.channels
    for a, b in zip(ds.axes, back.axes):
        assert (a.name, a.warp, a.sampling, a.range, a.periodic) == (
            b.name, b.warp, b.sampling, b.range, b.periodic)
        assert np.array_equal(a.values, b.values)
    doc = json.loads(merl.sidecar(tmp_path / "a.binary").read_text())
    assert "((j + 0.5)/90)^2" in doc["sampling"] and doc["dtype"] == "float32"
    # the stored doubles are value / scale, as any MERL reader expects
    _, planes, _ = independent_read(tmp_path / "a.binary")
    valid = ds.data[..., 0].reshape(-1) >= 0
    np.testing.assert_allclose(planes[0][valid] * RED_SCALE, ds.data[..., 0].reshape(-1)[valid],
                               rtol=1e-15)


def test05_round_trip_float64_within_one_ulp(tmp_path, rng):
    """MERL stores value / scale in float64 and x -> x·scale does not reach every double:
    the writer hits the value exactly where a double does (most), else within one ulp."""
    ds = _merl_dataset(np.float64, rng)
    write(tmp_path / "a.binary", ds)
    back = read(tmp_path / "a.binary")
    assert back.data.dtype == np.float64 and back.meta == ds.meta
    valid = ds.data >= 0
    assert np.array_equal(back.data[~valid], ds.data[~valid])
    ulps = np.abs(back.data[valid] - ds.data[valid]) / np.spacing(ds.data[valid])
    assert ulps.max() <= 1.0 and np.mean(ulps == 0) > 0.8


def test06_foreign_and_damaged_files(tmp_path, baked):
    # no sidecar: values as float64 and MERL's conventions as metadata
    p = tmp_path / "foreign.binary"
    p.write_bytes(baked.read_bytes())
    ds = read(p)
    assert ds.data.dtype == np.float64 and ds.meta["table"]["folds"] == ["isotropy",
                                                                         "reciprocity"]
    np.testing.assert_allclose(ds.data, read(baked).data, rtol=1e-7)
    # a sidecar that does not belong is ignored, loudly
    merl.sidecar(p).write_text(merl.sidecar(baked).read_text().replace('"sha256": "',
                                                                         '"sha256": "0'))
    with pytest.warns(UserWarning, match="does not match"):
        assert "source" in read(p).meta
    # truncated, or another header
    (tmp_path / "short.binary").write_bytes(baked.read_bytes()[:-8])
    with pytest.raises(InputError, match="34992012 bytes"):
        read(tmp_path / "short.binary")
    (tmp_path / "dims.binary").write_bytes(struct.pack("<3i", 180, 90, 90) +
                                           baked.read_bytes()[12:])
    with pytest.raises(InputError, match="not a valid merl file: header"):
        merl.read(tmp_path / "dims.binary")
    assert merl.sniff(baked.read_bytes()[:64]) and not merl.sniff(b"\x93NUMPY")


def test07_writer_refuses_other_layouts(tmp_path, rng):
    from brdfgen.io import Axis
    axes = [Axis.regular("theta_h", 0, math.pi / 2, 90), *merl.merl_axes()[1:]]
    ds = Dataset(np.zeros(merl.SHAPE + (3,), np.float32), axes, ("R", "G", "B"))
    with pytest.raises(InputError, match="axis 'theta_h' is not MERL's"):
        write(tmp_path / "x.binary", ds)
    with pytest.raises(InputError, match="MERL stores R, G, B"):
        write(tmp_path / "x.binary", Dataset(np.zeros(merl.SHAPE + (1,), np.float32),
                                             merl.merl_axes(), ("Y",)))
    assert not list(tmp_path.iterdir())
