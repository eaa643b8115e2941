"""kernels/table_param.h against its twin brdfgen/reference/table_param.py, and the
Rusinkiewicz identities the twin promises."""

import math

import numpy as np
import pyopencl as cl
import pytest

from brdfgen.cl.device_call import call_device
from brdfgen.conventions import direction_to_spherical
from brdfgen.reference import table_param as tp
from brdfgen.reference.frame import half_vector
from conftest import random_directions


def _angles(rng, n):
    return (rng.uniform(0, math.pi / 2, n), rng.uniform(0, 2 * math.pi, n),
            rng.uniform(0, math.pi / 2, n), rng.uniform(0, 2 * math.pi, n))


def test01_half_diff_to_directions_kernel_matches_twin(runtime, precision, rng):
    n = 20000
    th, ph, td, pd = (a.astype(precision).astype(np.float64) for a in _angles(rng, n))
    x = dict(th=th, ph=ph, td=td, pd=pd)
    out = call_device(runtime, ["table_param.h"],
                      "real3 a, b; half_diff_to_directions(th, ph, td, pd, &a, &b); wi = a; wo = b;"
                      "hf = half_frame_to_surface((real3)(0, 0, 1), cos(th), sin(th), cos(ph), "
                      "sin(ph));",
                      x, {"wi": "real3", "wo": "real3", "hf": "real3"}, precision)
    wi, wo = tp.half_diff_to_directions(th, ph, td, pd)
    atol = 3e-6 if precision == "float32" else 1e-14
    np.testing.assert_allclose(out["wi"], wi, atol=atol)
    np.testing.assert_allclose(out["wo"], wo, atol=atol)
    hf = tp.half_frame_to_surface(np.array([0.0, 0.0, 1.0]), np.cos(th), np.sin(th),
                                  np.cos(ph), np.sin(ph))
    np.testing.assert_allclose(out["hf"], hf, atol=atol)


def test02_directions_to_half_diff_kernel_matches_twin(runtime, precision, rng):
    n = 20000
    wi = random_directions(rng, n, grazing_fraction=0.05)
    wo = random_directions(rng, n, grazing_fraction=0.05)
    wi[:10] = wo[:10] = [0.0, 0.0, 1.0]          # h on the pole: φh = 0 by the rule
    x = {"wi": wi.astype(precision).astype(np.float64),
         "wo": wo.astype(precision).astype(np.float64)}
    out = call_device(runtime, ["table_param.h"],
                      "real a, b, c, d; directions_to_half_diff(wi, wo, &a, &b, &c, &d);"
                      "th = a; ph = b; td = c; pd = d;",
                      x, {"th": "real", "ph": "real", "td": "real", "pd": "real"}, precision)
    want = tp.directions_to_half_diff(x["wi"], x["wo"])
    # away from the ill-conditioned places (h near the pole for φh, d near its pole
    # for φd, near-opposite pairs) the two agree to the precision's rounding
    h = half_vector(x["wi"], x["wo"])
    good = np.linalg.norm(x["wi"] + x["wo"], axis=1) > 1e-2
    tol = 5e-4 if precision == "float32" else 1e-10
    for name, got, ref, mask in (("theta_h", out["th"], want[0], good),
                                 ("theta_d", out["td"], want[2], good),
                                 ("phi_h", out["ph"], want[1],
                                  good & (np.hypot(h[:, 0], h[:, 1]) > 1e-2)),
                                 ("phi_d", out["pd"], want[3], good & (np.sin(want[2]) > 1e-2))):
        d = np.abs(got - ref)[mask]
        d = np.minimum(d, 2 * math.pi - d) if name.startswith("phi") else d
        assert d.max() < tol, name
    assert np.all(out["ph"][:10] == 0) and np.all(want[1][:10] == 0)


def test03_round_trip_and_reciprocity_identity(rng):
    th, ph, td, pd = _angles(rng, 50000)
    wi, wo = tp.half_diff_to_directions(th, ph, td, pd)
    np.testing.assert_allclose(np.linalg.norm(wi, axis=1), 1.0, atol=1e-14)
    np.testing.assert_allclose(np.linalg.norm(wo, axis=1), 1.0, atol=1e-14)
    # the half vector of the pair is the h of (θh, φh)
    h = half_vector(wi, wo)
    np.testing.assert_allclose(h, np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph),
                                            np.cos(th)], -1), atol=1e-12)
    back = tp.directions_to_half_diff(wi, wo)
    sel = (np.sin(th) > 1e-6) & (np.sin(td) > 1e-6)
    for a, b in zip(back, (th, ph, td, pd)):
        d = np.abs(a - b)
        np.testing.assert_array_less(np.minimum(d, 2 * math.pi - d)[sel], 1e-9)
    # swapping wi and wo is φd -> φd + π (docs/formats.md, MERL)
    swapped = tp.directions_to_half_diff(wo, wi)
    d = np.abs(np.mod(swapped[3] - pd - math.pi + math.pi, 2 * math.pi) - math.pi)
    assert np.all(d[sel] < 1e-9)
    # θh + θd > π/2 with φd = 0 puts wi below the horizon: the Rusinkiewicz frame's sign
    wi0, _ = tp.half_diff_to_directions(0.6, 0.0, 1.2, 0.0)
    assert wi0[2] < 0


def test04_merl_reference_rotations():
    """MERL's std_coords_to_half_diff_coords rotates wi by −φh about z then by −θh about
    the binormal y with Rodrigues' formula; rebuild that independently and compare."""
    def rodrigues(v, axis, angle):
        axis = np.asarray(axis, float)
        return (v * math.cos(angle) + axis * np.dot(axis, v) * (1 - math.cos(angle))
                + np.cross(axis, v) * math.sin(angle))
    rng = np.random.default_rng(5)
    for _ in range(200):
        ti, to = rng.uniform(0.05, 1.5, 2)
        pi, po = rng.uniform(0, 2 * math.pi, 2)
        wi = np.array([math.sin(ti) * math.cos(pi), math.sin(ti) * math.sin(pi), math.cos(ti)])
        wo = np.array([math.sin(to) * math.cos(po), math.sin(to) * math.sin(po), math.cos(to)])
        h = (wi + wo) / np.linalg.norm(wi + wo)
        theta_h = math.acos(h[2])
        phi_h = math.atan2(h[1], h[0])
        d = rodrigues(rodrigues(wi, [0, 0, 1], -phi_h), [0, 1, 0], -theta_h)
        theta_d = math.acos(np.clip(d[2], -1, 1))
        phi_d = math.atan2(d[1], d[0])
        got = tp.directions_to_half_diff(wi, wo)
        assert abs(got[0] - theta_h) < 1e-9 and abs(got[2] - theta_d) < 1e-9
        for a, b in ((got[1], phi_h), (got[3], phi_d)):
            assert abs(math.remainder(a - b, 2 * math.pi)) < 1e-9


def _trig_and_sizes(rng, param):
    sizes = (5, 7, 3, 11) if param == tp.TABLE_PARAM_RUSINKIEWICZ else (4, 6, 5, 9)
    vals = [np.sort(rng.uniform(0, math.pi / 2 if k % 2 == 0 else 2 * math.pi, n))
            for k, n in enumerate(sizes)]
    return sizes, vals, tp.table_trig(vals)


@pytest.mark.parametrize("param", [tp.TABLE_PARAM_RUSINKIEWICZ, tp.TABLE_PARAM_SPHERICAL])
def test05_table_cell_directions_kernel_matches_twin(runtime, precision, rng, param):
    sizes, vals, trig = _trig_and_sizes(rng, param)
    n_cells = int(np.prod(sizes))
    dtype = np.dtype(precision)
    k = runtime.kernel("bake_table.cl", "table_directions", precision)
    mf = cl.mem_flags
    tbuf = cl.Buffer(runtime.context, mf.READ_ONLY | mf.COPY_HOST_PTR,
                     hostbuf=trig.astype(dtype))
    start, n = 17, n_cells - 17
    outs = [np.empty(n, dtype) for _ in range(6)]
    bufs = [cl.Buffer(runtime.context, mf.WRITE_ONLY, n * dtype.itemsize) for _ in range(6)]
    k(runtime.queue, (n,), None, np.uint32(start), np.int32(n), np.int32(param),
      *[np.uint32(s) for s in sizes], tbuf, *bufs)
    for o, b in zip(outs, bufs):
        cl.enqueue_copy(runtime.queue, o, b)
    wi, wo = tp.table_cell_directions(np.arange(start, n_cells), param, *sizes,
                                      trig.astype(dtype).astype(np.float64))
    atol = 2e-6 if precision == "float32" else 1e-14
    np.testing.assert_allclose(np.stack(outs[:3], -1), wi, atol=atol)
    np.testing.assert_allclose(np.stack(outs[3:], -1), wo, atol=atol)
    # the twin's cell -> angles mapping is the C-order one, and matches the direct formulas
    i0, i1, i2, i3 = tp.table_cell_indices(np.arange(start, n_cells), *sizes)
    if param == tp.TABLE_PARAM_RUSINKIEWICZ:
        ref = tp.half_diff_to_directions(vals[0][i0], vals[1][i1], vals[2][i2], vals[3][i3])
    else:
        from brdfgen.conventions import spherical_to_direction
        ref = (spherical_to_direction(vals[0][i0], vals[1][i1]),
               spherical_to_direction(vals[2][i2], vals[3][i3]))
    wi64, wo64 = tp.table_cell_directions(np.arange(start, n_cells), param, *sizes, trig)
    np.testing.assert_allclose(wi64, ref[0], atol=1e-14)
    np.testing.assert_allclose(wo64, ref[1], atol=1e-14)
    flat = np.ravel_multi_index((i0, i1, i2, i3), sizes)
    assert np.array_equal(flat, np.arange(start, n_cells))


def test06_table_value_kernel_matches_twin(runtime, precision, rng):
    n = 4000
    wi = random_directions(rng, n, lower=True)
    wo = random_directions(rng, n, lower=True)
    f = rng.uniform(0, 10, (n, 3))
    f[:5] = [np.inf, 1, 2]
    f[5:10] = [np.nan, 0.5, 0.25]
    x = {"wi": wi, "wo": wo, "f": f}
    out = call_device(runtime, ["table_param.h"], "v = table_value(f, wi, wo);", x,
                      {"v": "real3"}, precision)
    want = tp.table_value(f, wi, wo)
    np.testing.assert_allclose(out["v"], want, rtol=1e-6 if precision == "float32" else 0)
    below = (wi[:, 2] <= 0) | (wo[:, 2] <= 0)
    assert np.all(want[below] == tp.TABLE_INVALID) and np.all(np.isfinite(want))
    assert np.all(want[~below] >= 0)


def test07_spherical_cs_to_direction_kernel_matches_twin(runtime, precision, rng):
    n = 5000
    t, p = rng.uniform(0, math.pi / 2, n), rng.uniform(0, 2 * math.pi, n)
    x = {"ct": np.cos(t), "st": np.sin(t), "cp": np.cos(p), "sp": np.sin(p)}
    out = call_device(runtime, ["table_param.h"], "w = spherical_cs_to_direction(ct, st, cp, sp);"
                      "az = azimuth(w.y, w.x);", x, {"w": "real3", "az": "real"}, precision)
    w = tp.spherical_cs_to_direction(x["ct"], x["st"], x["cp"], x["sp"])
    atol = 2e-6 if precision == "float32" else 1e-15
    np.testing.assert_allclose(out["w"], w, atol=atol)
    _, phi = direction_to_spherical(w)
    az = tp.azimuth(w[:, 1], w[:, 0])
    np.testing.assert_allclose(az, phi, atol=1e-12)
    d = np.abs(out["az"] - az)
    assert np.max(np.minimum(d, 2 * math.pi - d)[t > 1e-3]) < (1e-3 if precision == "float32"
                                                               else 1e-10)
