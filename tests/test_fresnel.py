"""Fresnel: kernel vs NumPy twin, closed forms (normal incidence, Brewster, TIR), and the
conductor formula reducing to the dielectric one for k = 0."""

import numpy as np
import pytest

from brdfgen.cl.device_call import call_device
from brdfgen.reference.fresnel import fresnel_conductor, fresnel_dielectric


def _inputs(rng, n=20000):
    c = rng.uniform(-1, 1, n)
    c[:6] = [0.0, 1.0, -1.0, 1e-7, -1e-7, 0.5]
    eta = 10.0 ** rng.uniform(-0.7, 0.7, n)       # 0.2 .. 5, both sides of 1
    eta[:50] = 1.0 + 10.0 ** rng.uniform(-6, -2, 50)
    k = 10.0 ** rng.uniform(-3, 1, n)
    k[:100] = 0.0
    return c, eta, k


def test01_kernel_matches_twin(runtime, precision, rng):
    c, eta, k = _inputs(rng)
    dt = np.dtype(precision)
    c, eta, k = (x.astype(dt).astype(np.float64) for x in (c, eta, k))
    out = call_device(runtime, ["fresnel.h"],
                      "fd = fresnel_dielectric(c, eta); fc = fresnel_conductor(c, eta, k);",
                      {"c": c, "eta": eta, "k": k}, {"fd": "real", "fc": "real"}, precision)
    # Near the critical angle dF/d(cos θi) is unbounded: cos θt = sqrt(1 − sin²θt) turns a
    # rounding error ε of sin²θt into ε / (2 cos θt).  Hence the loose float32 bound.
    atol = 1e-4 if precision == "float32" else 1e-10
    np.testing.assert_allclose(out["fd"], fresnel_dielectric(c, eta), rtol=0, atol=atol)
    atol_c = atol
    np.testing.assert_allclose(out["fc"], fresnel_conductor(c, eta, k), rtol=0, atol=atol_c)


def test02_normal_incidence():
    eta = np.array([1.0001, 1.33, 1.5, 2.4, 4.0, 0.5])
    np.testing.assert_allclose(fresnel_dielectric(1.0, eta), ((eta - 1) / (eta + 1)) ** 2,
                               rtol=1e-12)
    n, k = np.array([0.18, 1.5]), np.array([3.42, 2.0])
    np.testing.assert_allclose(fresnel_conductor(1.0, n, k),
                               ((n - 1) ** 2 + k ** 2) / ((n + 1) ** 2 + k ** 2), rtol=1e-12)


def test03_brewster_angle():
    # At Brewster's angle tan θB = η the p-polarised reflectance vanishes, so the
    # unpolarised value is Rs/2 with Rs = ((cos θi − η cos θt)/(cos θi + η cos θt))².
    for eta in (1.33, 1.5, 2.0):
        tb = np.arctan(eta)
        ci = np.cos(tb)
        ct = np.sqrt(1 - np.sin(tb) ** 2 / eta**2)
        rs = ((ci - eta * ct) / (ci + eta * ct)) ** 2
        assert fresnel_dielectric(ci, eta) == pytest.approx(rs / 2, rel=1e-12)
        # and it is the minimum over angle of Rp: check the unpolarised curve has Rs/2 there
        assert fresnel_conductor(ci, eta, 0.0) == pytest.approx(rs / 2, rel=1e-10)


def test04_glass_45_degrees():
    # Hecht, Optics (4th ed.) fig. 4.49: η = 1.5 at 45° gives Rs ≈ 0.0920, Rp ≈ 0.0085.
    assert fresnel_dielectric(np.cos(np.radians(45)), 1.5) == pytest.approx(
        0.5 * (0.0920 + 0.0085), abs=2e-4)


def test05_total_internal_reflection():
    eta = 1 / 1.5
    critical = np.sqrt(1 - eta**2)         # cos of the critical angle inside the glass
    c = np.array([critical * 0.999, critical * 0.5, 0.0])
    np.testing.assert_array_equal(fresnel_dielectric(c, eta), 1.0)
    assert fresnel_dielectric(critical * 1.01, eta) < 1.0
    # light arriving from below (cos < 0) through η = 1.5 sees the inverted ratio
    assert fresnel_dielectric(-0.3, 1.5) == fresnel_dielectric(0.3, 1 / 1.5)


def test06_conductor_with_k0_is_dielectric(rng):
    c = rng.uniform(0, 1, 10000)
    eta = 10.0 ** rng.uniform(-0.5, 0.6, 10000)
    np.testing.assert_allclose(fresnel_conductor(c, eta, 0.0), fresnel_dielectric(c, eta),
                               atol=1e-12)


def test07_range_and_finiteness(runtime, precision, rng):
    c, eta, k = _inputs(rng)
    out = call_device(runtime, ["fresnel.h"],
                      "fd = fresnel_dielectric(c, eta); fc = fresnel_conductor(c, eta, k);",
                      {"c": c, "eta": eta, "k": k}, {"fd": "real", "fc": "real"}, precision)
    for v in out.values():
        assert np.all(np.isfinite(v)) and np.all(v >= 0) and np.all(v <= 1)
