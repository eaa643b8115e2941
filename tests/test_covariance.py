"""Covariances: kernel vs twin, h/h⁻¹ values from docs/model.md §1.2, stable eigensolve."""

import numpy as np
import pytest

from brdfgen.cl.device_call import call_device
from brdfgen.reference import covariance as cv


def test01_h_values():
    # docs/model.md §1.2 test values, computed from the formula
    want = {0.05: 0.038483, 0.1: 0.086287, 0.2: 0.205208, 0.3: 0.362343, 0.5: 0.874472,
            0.8: 3.594453}
    for a, h in want.items():
        assert cv.roughness_to_variance(a) == pytest.approx(h, abs=1e-6)
    assert cv.hg_variance(0.9) == pytest.approx(0.090751, abs=1e-6)
    a = np.geomspace(1e-4, 0.9999, 200)
    np.testing.assert_allclose(cv.variance_to_roughness(cv.roughness_to_variance(a)), a, rtol=1e-9)


def test02_kernel_matches_twin(runtime, precision, rng):
    n = 20000
    a = 10.0 ** rng.uniform(-4, 0, n)
    a[:4] = [0.0, 1.0, 0.9999, 1e-4]
    d1, d2 = cv.roughness_to_variance(a), cv.roughness_to_variance(rng.permutation(a))
    phi = rng.uniform(-np.pi, np.pi, n)
    d2[:100] = d1[:100]                       # isotropic: Σ ∝ I
    g = rng.uniform(0, 1, n)
    x = {k: np.asarray(v).astype(precision).astype(np.float64) for k, v in
         dict(a=a, d1=d1, d2=d2, c=np.cos(phi), s=np.sin(phi), g=g).items()}
    out = call_device(
        runtime, ["covariance.h"],
        "h = roughness_to_variance(a); hi = variance_to_roughness(d1); hg = hg_variance(g);"
        "cov = cov_rotated_diag(d1, d2, c, s); real l1, l2, cp, sp;"
        "cov_principal(cov, &l1, &l2, &cp, &sp); eig = (real3)(l1, l2, R(0.0));"
        "vec = (real3)(cp, sp, R(0.0));",
        x, {"h": "real", "hi": "real", "hg": "real", "cov": "real3", "eig": "real3",
            "vec": "real3"}, precision)
    f32 = precision == "float32"
    rtol = 5e-5 if f32 else 1e-12
    # h(α) has condition number ~ 1/(1 − α^1.1): near α = 1 float32 keeps 3-4 digits
    near1 = x["a"] > 0.99
    np.testing.assert_allclose(out["h"][~near1], cv.roughness_to_variance(x["a"][~near1]),
                               rtol=rtol, atol=1e-30)
    np.testing.assert_allclose(out["h"][near1], cv.roughness_to_variance(x["a"][near1]),
                               rtol=1e-2 if f32 else 1e-9)
    np.testing.assert_allclose(out["hi"], cv.variance_to_roughness(x["d1"]), rtol=rtol, atol=1e-30)
    np.testing.assert_allclose(out["hg"], cv.hg_variance(x["g"]), rtol=rtol, atol=1e-30)
    cov = cv.cov_rotated_diag(x["d1"], x["d2"], x["c"], x["s"])
    scale = np.maximum(np.maximum(x["d1"], x["d2"]), 1e-300)[:, None]
    np.testing.assert_allclose(out["cov"] / scale, cov / scale, atol=1e-6 if f32 else 1e-14)
    # the device eigensolve of the device covariance agrees with the twin's of the same
    l1, l2, c, s = cv.cov_principal(out["cov"].astype(np.float64))
    hi = np.maximum(l1, 1e-300)
    np.testing.assert_allclose(out["eig"][:, 0], l1, rtol=1e-5 if f32 else 1e-12, atol=1e-30)
    np.testing.assert_allclose(out["eig"][:, 1] / hi, l2 / hi, atol=1e-5 if f32 else 1e-12)
    distinct = (l1 - l2) > 1e-3 * hi      # the direction is defined only for distinct λ
    np.testing.assert_allclose(np.abs(np.sum(out["vec"][distinct, :2] * np.stack(
        [c, s], -1)[distinct], -1)), 1.0, atol=1e-4 if f32 else 1e-10)
    assert np.all(np.isfinite(out["vec"])) and np.all(out["eig"] >= 0)
    np.testing.assert_allclose(np.linalg.norm(out["vec"][:, :2], axis=1), 1.0, atol=1e-5)


def test03_eigenvector_is_the_rotation(rng):
    """For d1 > d2 the principal axis of R(φ) diag(d1, d2) R(φ)ᵀ is ±(cos φ, sin φ)."""
    n = 5000
    phi = rng.uniform(-np.pi, np.pi, n)
    d2 = rng.uniform(0.01, 1, n)
    d1 = d2 * rng.uniform(1.01, 100, n)
    l1, l2, c, s = cv.cov_principal(cv.cov_rotated_diag(d1, d2, np.cos(phi), np.sin(phi)))
    np.testing.assert_allclose(l1, d1, rtol=1e-10)
    np.testing.assert_allclose(l2, d2, rtol=1e-7)
    np.testing.assert_allclose(np.abs(c * np.cos(phi) + s * np.sin(phi)), 1.0, atol=1e-6)


def test04_isotropic_has_no_nan():
    l1, l2, c, s = cv.cov_principal(np.array([[0.3, 0.0, 0.3], [0.0, 0.0, 0.0]]))
    assert np.all(np.isfinite([l1, l2, c, s])) and np.all(c == 1.0) and np.all(s == 0.0)
    np.testing.assert_allclose(l1, [0.3, 0.0])
    np.testing.assert_allclose(l2, [0.3, 0.0])
