"""kernels/lut_lookup.h against its twin (brdfgen/reference/lut_lookup.py) and against
Dataset.sample; brdfgen.lut.pack_for_device's layout."""

import numpy as np
import pytest

from brdfgen.errors import InputError
from brdfgen.io import Axis, Dataset
from brdfgen.lut import bake_lut, pack_for_device
from brdfgen.cl.device_call import call_device
from brdfgen.reference.lut_lookup import lut_lookup, lut_lookup3, lut_lookup4, lut_upper

AX4 = [("cos_theta", 0.0, 1.0, 7, "sqrt", "nodes"), ("alpha", 0.0, 1.0, 5, "linear", "centers"),
       ("eta", 1 / 32, 4.0, 6, "log", "nodes"), ("kappa", 0.0, 10.0, 4, "square", "centers")]
AX3 = [("cos_theta", 0.0, 1.0, 9, "linear", "centers"), ("alpha", 0.0, 1.0, 6, "sqrt", "nodes"),
       ("eta", 0.25, 1.0, 5, "linear", "nodes")]


def _dataset(rng, spec, channels=("v",)):
    axes = [Axis.regular(*a) for a in spec]
    data = rng.random(tuple(a.values.size for a in axes) + (len(channels),))
    return Dataset(data, axes, channels)


def _inside(rng, ds, n):
    """Physical points uniform inside every axis range."""
    return [rng.uniform(min(a.range), max(a.range), n) for a in ds.axes]


def _anywhere(rng, ds, n):
    """Points up to 30% beyond either end of every range (negative ones included)."""
    out = []
    for a in ds.axes:
        lo, hi = sorted(a.range)
        x = rng.uniform(lo - 0.3 * (hi - lo), hi + 0.3 * (hi - lo), n)
        x[:5] = [lo, hi, lo - 1.0, hi + 1.0, 0.5 * (lo + hi)]
        out.append(x)
    return out


def _device(runtime, precision, packed, coords):
    import pyopencl.array as cla
    dtype = runtime.check_precision(precision)
    q = runtime.queue
    n = coords[0].size
    kernel = runtime.kernel("lut_lookup.cl", f"lut_lookup{len(coords)}_points", precision)
    bufs = [cla.to_device(q, np.ascontiguousarray(a, dtype)) for a in [packed, *coords]]
    out = cla.empty(q, n, dtype)
    kernel(q, (n,), None, *[b.data for b in bufs], out.data, np.int32(n))
    return out.get()


def test00_upper_index_matches_twin(runtime):
    i = np.array([0, 0, 3, 4, 7, 8])
    n = np.array([1, 2, 5, 5, 9, 9])
    got = call_device(runtime, ["lut_lookup.h"], "u = lut_upper((int)j, (int)m);",
                      dict(j=i, m=n), {"u": "int"})
    np.testing.assert_array_equal(got["u"], lut_upper(i, n))
    np.testing.assert_array_equal(lut_upper(i, n), [0, 1, 4, 4, 8, 8])


@pytest.mark.parametrize("spec", [AX3, AX4], ids=["3d", "4d"])
def test01_device_matches_twin(runtime, precision, rng, spec):
    ds = _dataset(rng, spec)
    packed = pack_for_device(ds)
    coords = _anywhere(rng, ds, 4000)
    twin = (lut_lookup3 if len(spec) == 3 else lut_lookup4)(packed, *coords)
    got = _device(runtime, precision, packed, coords)
    assert np.all(np.isfinite(got))
    tol = 1e-12 if precision == "float64" else 2e-5
    np.testing.assert_allclose(got, twin, rtol=0, atol=tol)


@pytest.mark.parametrize("spec", [AX3, AX4], ids=["3d", "4d"])
def test02_twin_matches_dataset_sample(rng, spec):
    ds = _dataset(rng, spec)
    packed = pack_for_device(ds)
    coords = _inside(rng, ds, 3000)
    names = [a.name for a in ds.axes]
    ref = ds.sample(**dict(zip(names, coords)))[..., 0]
    np.testing.assert_allclose(lut_lookup(packed, *coords), ref, rtol=0, atol=1e-12)
    # at the samples themselves the lookup returns the data
    grids = np.meshgrid(*[a.values for a in ds.axes], indexing="ij")
    np.testing.assert_allclose(lut_lookup(packed, *[g.ravel() for g in grids]),
                               ds.data[..., 0].ravel(), rtol=0, atol=1e-12)


def test03_clamps_outside_the_range(rng):
    ds = _dataset(rng, AX4)
    packed = pack_for_device(ds)
    coords = _anywhere(rng, ds, 2000)
    clamped = [np.clip(x, min(a.range), max(a.range)) for x, a in zip(coords, ds.axes)]
    np.testing.assert_array_equal(lut_lookup4(packed, *coords), lut_lookup4(packed, *clamped))
    assert np.all(np.isfinite(lut_lookup4(packed, *[np.full(3, np.nan)] * 4)))


def test04_descending_axis(runtime, precision, rng):
    """A top_down LUT (α axis from 1 to 0) looks up the same values as its ascending twin."""
    up = _dataset(rng, AX3)
    a = up.axes[1]
    down_axes = [up.axes[0], Axis.regular(a.name, 1.0, 0.0, a.values.size, a.warp, a.sampling),
                 up.axes[2]]
    down = Dataset(up.data[:, ::-1].copy(), down_axes, up.channels)
    assert down.axes[1].values[0] == 1.0
    coords = _inside(rng, up, 2000)
    ref = lut_lookup3(pack_for_device(up), *coords)
    np.testing.assert_allclose(lut_lookup3(pack_for_device(down), *coords), ref, atol=1e-12)
    tol = 1e-12 if precision == "float64" else 2e-5
    np.testing.assert_allclose(_device(runtime, precision, pack_for_device(down), coords), ref,
                               atol=tol)


def test05_pack_layout(rng):
    ds = _dataset(rng, AX4, channels=("a", "b"))
    with pytest.raises(InputError) as exc:
        pack_for_device(ds)
    assert exc.value.parameter == "channel"
    packed = pack_for_device(ds, channel="b")
    assert packed.dtype == np.float64 and packed[0] == 4
    header = packed[1:21].reshape(4, 5)
    np.testing.assert_array_equal(header[:, 0], [7, 5, 6, 4])            # sizes
    np.testing.assert_array_equal(header[:, 1], [1, 0, 3, 2])            # sqrt linear log square
    np.testing.assert_array_equal(header[:, 2], [1, 0, 1, 0])            # nodes / centres
    np.testing.assert_allclose(header[2, 3:], np.log([1 / 32, 4.0]))     # warped range ends
    np.testing.assert_array_equal(packed[21:], ds.data[..., 1].ravel())  # data in C order
    with pytest.raises(InputError) as exc:
        pack_for_device(ds, channel="c")
    assert exc.value.parameter == "channel"


def test06_irregular_axis_is_refused(rng):
    ds = _dataset(rng, AX3)
    ds.axes[0].values = ds.axes[0].values ** 1.5
    with pytest.raises(InputError) as exc:
        pack_for_device(ds)
    assert exc.value.parameter == "axes.cos_theta"


def test07_single_sample_axis(rng):
    spec = [AX3[0], ("alpha", 0.0, 1.0, 1, "linear", "centers"), AX3[2]]
    ds = _dataset(rng, spec)
    packed = pack_for_device(ds)
    coords = _inside(rng, ds, 500)
    other = [coords[0], rng.random(500), coords[2]]
    np.testing.assert_array_equal(lut_lookup3(packed, *coords), lut_lookup3(packed, *other))


def test08_baked_lut_round_trip(runtime):
    """A baked TIR LUT looked up on the device at its own nodes gives its data back, and
    η >= 1 clamps to the η = 1 nodes, where τ = 1."""
    ds = bake_lut("tir", resolution=(6, 5, 4), dtype="float64")
    packed = pack_for_device(ds)
    grids = [g.ravel() for g in np.meshgrid(*[a.values for a in ds.axes], indexing="ij")]
    got = _device(runtime, "float64", packed, grids)
    np.testing.assert_allclose(got, ds.data.ravel(), rtol=0, atol=1e-14)
    above = _device(runtime, "float64", packed, [grids[0], grids[1], np.full(grids[0].size, 1.7)])
    np.testing.assert_array_equal(above, 1.0)
