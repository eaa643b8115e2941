"""kernels/calibration.h (the calibrated model's correction) against its twin
brdfgen/reference/calibration.py, and the properties the correction promises: reciprocity,
the half-turn and isotropy symmetries, interpolation through the nodes, the energy guard
in (0, 1], non-negative values."""

import math

import numpy as np
import pyopencl as cl
import pyopencl.array as cla
import pytest

from brdfgen.reference import calibration as C
from brdfgen.reference.mc_rng import MC_TAG_EVAL, MC_TAG_FORWARD
from conftest import random_directions


def _table(rng, ni=5, nj=3, nh=6, np_=8, ns=7, nsp=3, relative=False):
    """A packed table with random residuals, certainties (a few bins unreachable) and
    energy scales; ``relative``: the azimuth mode (False/True: absolute/relative, or a
    CALIB_AZ_* value)."""
    mode = int(relative)
    theta = np.sort(rng.uniform(0, 88, ni))
    theta[0] = 0.0
    iso = mode == C.CALIB_AZ_RELATIVE
    nj = 1 if iso else nj
    nsp = 1 if iso else nsp
    head = np.zeros(C.CALIB_HEADER)
    head[C.CALIB_N_THETA], head[C.CALIB_N_PHI] = ni, nj
    head[C.CALIB_N_THETA_H], head[C.CALIB_N_PHI_H] = nh, np_
    head[C.CALIB_RELATIVE] = float(mode)
    head[C.CALIB_N_SCALE_THETA], head[C.CALIB_N_SCALE_PHI] = ns, nsp
    res = rng.normal(0, 0.3, (ni, nj, nh, np_, 3))
    cert = rng.uniform(0.0, 0.02, (ni, nj, nh, np_))
    cert[rng.random(cert.shape) < 0.1] = 0.0
    bins = np.concatenate([res * cert[..., None], cert[..., None]], -1)
    scale = rng.uniform(0.5, 1.0, (ns, nsp, 3))
    return np.concatenate([head, np.cos(np.radians(theta)), bins.ravel(), scale.ravel()])


MODES = [C.CALIB_AZ_ABSOLUTE, C.CALIB_AZ_RELATIVE, C.CALIB_AZ_TURNED]
MODE_IDS = ["absolute", "relative", "turned"]


def _probe(runtime, precision, calib, wi, wo, f, top, nh=6, np_=8, relative=False):
    dtype = np.dtype(precision)
    q = runtime.queue
    n = wi.shape[0]

    def dev(x, dt=dtype):
        return cla.to_device(q, np.ascontiguousarray(x, dt))
    outs = [cla.empty(q, 3 * n, dtype), cla.empty(q, n, np.int32), cla.empty(q, 3 * n, dtype),
            cla.empty(q, 3 * n, dtype), cla.empty(q, 3 * n, dtype), cla.empty(q, 3 * n, dtype)]
    args = [dev(calib)] + [dev(wi[:, j]) for j in range(3)] + [dev(wo[:, j]) for j in range(3)] \
        + [dev(f.ravel()), dev(top.ravel())]
    k = runtime.kernel("calibration_probe.cl", "calibration_probe", precision)
    k(q, (n,), None, *[a.data for a in args], np.int32(nh), np.int32(np_), np.int32(relative),
      *[o.data for o in outs], np.uint32(n))
    cl.enqueue_barrier(q)
    coords, b, look, res, sc, brdf = (o.get() for o in outs)
    return {"coords": coords.reshape(n, 3).astype(np.float64), "bin": b,
            "lookup": look.reshape(n, 3).astype(np.float64),
            "residual": res.reshape(n, 3).astype(np.float64),
            "scale": sc.reshape(n, 3).astype(np.float64),
            "brdf": brdf.reshape(n, 3).astype(np.float64)}


def _pairs(rng, n):
    wi = random_directions(rng, n, grazing_fraction=0.05)
    wo = random_directions(rng, n, grazing_fraction=0.05)
    wi[:20] = [0.0, 0.0, 1.0]            # normal incidence: azimuth undefined
    wo[20:40] = wi[20:40] * [1, 1, 1]    # h = wi
    return wi, wo


def test01_azimuth_polynomial_against_atan2(rng):
    x, y = rng.normal(size=(2, 200000))
    x[:5], y[:5] = [1, 0, -1, 0, 0], [0, 1, 0, -1, 0]
    got = C.calibration_azimuth(x, y)
    want = np.mod(np.arctan2(y, x), 2 * np.pi)
    d = np.abs(got - want)
    d = np.minimum(d, 2 * np.pi - d)
    assert np.max(d[1:4]) < 2e-6 and got[4] == 0.0
    assert np.max(d) < 2e-6
    assert np.all((got >= 0) & (got < 2 * np.pi))


def test02_walk_tag_differs_from_the_reference_estimators():
    assert C.CALIB_MC_TAG not in (MC_TAG_EVAL, MC_TAG_FORWARD)


@pytest.mark.parametrize("relative", MODES, ids=MODE_IDS)
def test03_kernel_matches_twin(runtime, precision, rng, relative):
    calib = _table(rng, relative=relative)
    wi, wo = _pairs(rng, 6000)
    f = rng.uniform(0, 2, (wi.shape[0], 3))
    f[:50] = 0.0
    top = f * rng.uniform(0, 1, f.shape)
    got = _probe(runtime, precision, calib, wi, wo, f, top, relative=relative)
    phi_i, u, phi_h = C.calibration_coords(wi, wo, relative)
    tol = 1e-12 if precision == "float64" else 2e-5
    np.testing.assert_allclose(got["coords"][:, 1], u, atol=tol * 10)
    dphi = np.abs(got["coords"][:, 2] - phi_h)
    assert np.quantile(np.minimum(dphi, 2 * np.pi - dphi), 0.999) < tol * 100
    np.testing.assert_allclose(got["coords"][:, 0], phi_i, atol=tol * 100)
    same_bin = np.mean(got["bin"] == C.calibration_bin(wi, wo, 6, 8, relative))
    assert same_bin > (0.99999 if precision == "float64" else 0.999)
    # values: the same except where a float32 coordinate crossed a cell edge
    for key, want in (("lookup", C.calibration_lookup(calib, wi, wo)),
                      ("residual", C.calibration_residual(calib, wi, wo)),
                      ("scale", C.calibration_energy_scale(calib, wi)),
                      ("brdf", C.calibrated_brdf(calib, f, top, wi, wo))):
        err = np.abs(got[key] - want).reshape(want.shape[0], -1).max(axis=1)
        limit = 1e-9 if precision == "float64" else 2e-3
        assert np.quantile(err, 0.999) < limit, key


def test04_residual_is_reciprocal_and_clamped(rng):
    for relative in MODES:
        calib = _table(rng, relative=relative)
        wi, wo = _pairs(rng, 4000)
        np.testing.assert_array_equal(C.calibration_residual(calib, wi, wo),
                                      C.calibration_residual(calib, wo, wi))
        f = rng.uniform(0, 0.2, (wi.shape[0], 3))
        top = 0.5 * f
        g = C.calibrated_brdf(calib, f, top, wi, wo)
        assert np.all(g >= 0) and np.all(np.isfinite(g))
        np.testing.assert_array_equal(g, C.calibrated_brdf(calib, f, top, wo, wi))
        # the top lobe passes the energy scale untouched: with no residual and nothing
        # below the top lobe (f = f_top), the calibrated value is f_top whatever s is
        ni = int(calib[C.CALIB_N_THETA])
        n_res = ni * int(calib[C.CALIB_N_PHI]) * int(calib[C.CALIB_N_THETA_H]) * \
            int(calib[C.CALIB_N_PHI_H]) * 4
        flat = calib.copy()
        bins = flat[C.CALIB_HEADER + ni:C.CALIB_HEADER + ni + n_res].reshape(-1, 4)
        bins[:, :3] = 0.0
        above = (wi[:, 2] > 0) & (wo[:, 2] > 0)
        np.testing.assert_allclose(C.calibrated_brdf(flat, top, top, wi, wo)[above],
                                   top[above], rtol=1e-12)
        assert np.any(C.calibration_energy_scale(flat, wi) < 0.99)   # s is not 1 here
        # the clamp: where the residual is more negative than the model (f + R < 0), the
        # deeper part is 0, not negative -- what is left is the top lobe scaled by 1 − s
        bins[:, :3] = -10.0 * bins[:, 3:4]                 # R = −10 /sr, f ≤ 0.2 /sr
        s_io = C.calibration_energy_scale(flat, wi) * C.calibration_energy_scale(flat, wo)
        np.testing.assert_allclose(C.calibrated_brdf(flat, f, top, wi, wo)[above],
                                   np.maximum(top * (1.0 - s_io), 0.0)[above], rtol=1e-12, atol=1e-15)


def _half_turn_symmetric_normal_node(calib, ni=5, nj=3, nh=6, np_=8):
    """Make the θ = 0 node of a packed table one table, symmetric under φh → φh + π."""
    bins = calib[C.CALIB_HEADER + ni:C.CALIB_HEADER + ni + ni * nj * nh * np_ * 4] \
        .reshape(ni, nj, nh, np_, 4)
    bins[0] = 0.5 * (bins[0, :1] + np.roll(bins[0, :1], np_ // 2, axis=-2))


def test05_half_turn_and_isotropy(rng):
    """Absolute and turned tables: turning both directions by π about z changes nothing
    (the half turn maps every anisotropic stack onto itself; a turned table's
    normal-incidence node is symmetric under it, as brdfgen.calibrated.build makes it);
    relative (isotropic) tables: turning both by any angle changes nothing."""
    wi, wo = _pairs(rng, 3000)
    wi, wo = wi[40:], wo[40:]            # pairs with a defined incident azimuth
    flip = np.array([-1.0, -1.0, 1.0])
    for mode in (C.CALIB_AZ_ABSOLUTE, C.CALIB_AZ_TURNED):
        a = _table(rng, relative=mode)
        if mode == C.CALIB_AZ_TURNED:
            _half_turn_symmetric_normal_node(a)
        np.testing.assert_allclose(C.calibration_residual(a, wi * flip, wo * flip),
                                   C.calibration_residual(a, wi, wo), atol=1e-12)
        np.testing.assert_allclose(C.calibration_energy_scale(a, wi * flip),
                                   C.calibration_energy_scale(a, wi), atol=1e-12)
    r = _table(rng, relative=True)
    t = rng.uniform(0, 2 * np.pi, wi.shape[0])[:, None]

    def rot(w):
        return np.concatenate([np.cos(t) * w[:, :1] - np.sin(t) * w[:, 1:2],
                               np.sin(t) * w[:, :1] + np.cos(t) * w[:, 1:2], w[:, 2:]], -1)
    np.testing.assert_allclose(C.calibration_residual(r, rot(wi), rot(wo)),
                               C.calibration_residual(r, wi, wo), atol=1e-5)


def test05b_turned_tables_are_continuous_at_normal_incidence(runtime, precision, rng):
    """Turned mode: light at normal incidence has no azimuth, so its node (walked once,
    binned from x) is read with absolute half-vector azimuths; a light tilted by 1e-6 rad
    toward any azimuth reads the same value (measured from the light's azimuth, each φ node
    of that row would be the normal table turned by a different angle)."""
    calib = _table(rng, relative=C.CALIB_AZ_TURNED)
    ni, nj, nh, np_ = 5, 3, 6, 8
    n = 2000
    res = calib[C.CALIB_HEADER + ni:C.CALIB_HEADER + ni + ni * nj * nh * np_ * 4] \
        .reshape(ni, nj, nh, np_, 4)
    res[0] = res[0, :1]                          # one normal-incidence table for every φ node
    wo = random_directions(rng, n)
    phi = rng.uniform(0, 2 * np.pi, n)
    tilt = 1e-6
    wi = np.stack([np.sin(tilt) * np.cos(phi), np.sin(tilt) * np.sin(phi),
                   np.full(n, np.cos(tilt))], -1)
    z = np.broadcast_to([0.0, 0.0, 1.0], wi.shape)
    at_z = C.calibration_lookup(calib, z, wo)
    # a tilt of 1e-6 moves h by ~1e-6: the lookup moves by that times its slope, which is
    # large only where a bin's certainty is tiny
    d = np.abs(C.calibration_lookup(calib, wi, wo) - at_z).max(axis=1)
    assert np.quantile(d, 0.999) < 1e-4 and d.max() < 1e-3
    f = np.zeros((n, 3))
    got = _probe(runtime, precision, calib, wi, wo, f, f, relative=C.CALIB_AZ_TURNED)
    err = np.abs(got["lookup"] - at_z).max(axis=1)
    assert np.quantile(err, 0.999) < (1e-4 if precision == "float64" else 2e-3)


def test06_interpolation_passes_through_nodes_and_bins(rng):
    """At an incident node and a half vector at a bin centre the lookup returns that bin's
    residual (the interpolation weights select one bin; the azimuth polynomial's 1.7e-6
    rad leaves ~1e-6 of a neighbour, scaled by the certainties' ratio)."""
    ni, nj, nh, np_ = 4, 3, 5, 6
    calib = _table(rng, ni, nj, nh, np_)
    mu = calib[C.CALIB_HEADER:C.CALIB_HEADER + ni]
    bins = calib[C.CALIB_HEADER + ni:C.CALIB_HEADER + ni + ni * nj * nh * np_ * 4] \
        .reshape(ni, nj, nh, np_, 4)
    for i in range(1, ni):
        for j in range(nj):
            for a in range(nh):
                for b in range(np_):
                    if bins[i, j, a, b, 3] < 2e-3:
                        continue
                    phi_i = j * math.pi / nj
                    st = math.sqrt(1 - mu[i] ** 2)
                    wi = np.array([st * math.cos(phi_i), st * math.sin(phi_i), mu[i]])
                    u = (a + 0.5) / nh
                    ch = 1 - u ** 4
                    sh = math.sqrt(1 - ch * ch)
                    ph = (b + 0.5) / np_ * 2 * math.pi
                    h = np.array([sh * math.cos(ph), sh * math.sin(ph), ch])
                    wo = 2 * (wi @ h) * h - wi
                    if wi @ h <= 0 or wo[2] <= 0:
                        continue
                    got = C.calibration_lookup(calib, wi[None], wo[None] / np.linalg.norm(wo))
                    want = bins[i, j, a, b, :3] / bins[i, j, a, b, 3]
                    np.testing.assert_allclose(got[0], want, rtol=1e-4, atol=1e-4)


def test07_energy_scale_bounds_and_no_scale_table(rng):
    calib = _table(rng)
    w = random_directions(rng, 5000)
    s = C.calibration_energy_scale(calib, w)
    assert np.all(s >= 0.5 - 1e-12) and np.all(s <= 1.0 + 1e-12)
    calib[C.CALIB_N_SCALE_THETA] = 0
    np.testing.assert_array_equal(C.calibration_energy_scale(calib, w), 1.0)
    assert C.calibration_energy_scale(calib, w).shape == (5000, 3)


def test08_below_horizon_is_left_alone(rng):
    calib = _table(rng)
    wi = random_directions(rng, 500, lower=True)
    wo = random_directions(rng, 500, lower=True)
    f = rng.uniform(0, 1, (500, 3))
    below = (wi[:, 2] <= 0) | (wo[:, 2] <= 0)
    g = C.calibrated_brdf(calib, f, 0.5 * f, wi, wo)
    np.testing.assert_array_equal(g[below], f[below])
    np.testing.assert_array_equal(C.calibration_residual(calib, wi, wo)[below], 0.0)
