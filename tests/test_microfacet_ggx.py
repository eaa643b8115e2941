"""Anisotropic GGX: kernel vs NumPy twin, normalisation, projected area, finiteness, and a
chi-square goodness-of-fit test of the visible-normal sampler."""

import numpy as np
import pytest
from scipy import stats

from brdfgen.cl.device_call import call_device
from brdfgen.reference import microfacet_ggx as ggx
from brdfgen.reference.frame import dot
from conftest import hemisphere_quadrature as _hemisphere_quadrature
from conftest import random_alphas, random_directions

N = 20000


def _round(x, precision):
    """Inputs as the device sees them, so the comparison measures arithmetic, not input
    rounding (D at α = 1e-4 changes by O(1) when wm moves by one float32 ulp)."""
    return np.asarray(x).astype(precision).astype(np.float64)


def _inputs(rng, precision):
    w = random_directions(rng, N)
    v = random_directions(rng, N)
    wm = random_directions(rng, N, grazing_fraction=0.05)
    ax, ay = random_alphas(rng, N), random_alphas(rng, N)
    # a share of normals right at the peak of D, where the small-α cases live
    m = N // 5
    wm[:m] = ggx.sample_ggx_vndf(w[:m], ax[:m], ay[:m], rng.random(m), rng.random(m))
    wm[:10] = [0.0, 0.0, 1.0]
    return {k: _round(a, precision) for k, a in
            dict(w=w, v=v, wm=wm, ax=ax, ay=ay, u1=rng.random(N), u2=rng.random(N)).items()}


def test01_kernel_matches_twin(runtime, precision, rng):
    x = _inputs(rng, precision)
    out = call_device(
        runtime, ["microfacet_ggx.h"],
        "d = ggx_d(wm, ax, ay); lam = ggx_lambda(w, ax, ay); g1 = smith_g1(w, ax, ay);"
        "g2 = smith_g2(w, v, ax, ay); pdf = ggx_vndf_pdf(w, wm, ax, ay);"
        "s = sample_ggx_vndf(w, ax, ay, u1, u2);",
        x, {"d": "real", "lam": "real", "g1": "real", "g2": "real", "pdf": "real",
            "s": "real3"}, precision)
    f32 = precision == "float32"
    w, v, wm, ax, ay = x["w"], x["v"], x["wm"], x["ax"], x["ay"]
    # Per-function tolerances: relative for the positive quantities (a few ulp of the
    # precision times the conditioning of the formula), absolute for unit vectors.
    rtol = 2e-5 if f32 else 1e-12
    np.testing.assert_allclose(out["d"], ggx.ggx_d(wm, ax, ay), rtol=rtol, atol=0)
    ref_lam = ggx.ggx_lambda(w, ax, ay)
    fin = np.isfinite(ref_lam)
    np.testing.assert_allclose(out["lam"][fin], ref_lam[fin], rtol=rtol, atol=0)
    np.testing.assert_allclose(out["g1"], ggx.smith_g1(w, ax, ay), rtol=rtol, atol=1e-30)
    np.testing.assert_allclose(out["g2"], ggx.smith_g2(w, v, ax, ay), rtol=rtol, atol=1e-30)
    # the pdf inherits D's conditioning and w·wm's cancellation for grazing w
    np.testing.assert_allclose(out["pdf"], ggx.ggx_vndf_pdf(w, wm, ax, ay),
                               rtol=1e-3 if f32 else 1e-9, atol=1e-30)
    s_ref = ggx.sample_ggx_vndf(w, ax, ay, x["u1"], x["u2"])
    np.testing.assert_allclose(out["s"], s_ref, rtol=0, atol=2e-3 if f32 else 1e-9)
    np.testing.assert_allclose(np.linalg.norm(out["s"], axis=1), 1.0, atol=1e-6 if f32 else 1e-13)


def test02_finite_everywhere(runtime, precision, rng):
    """θ up to exactly 90°, α down to 1e-4: no NaN or Inf in D, G1, G2, pdf, samples."""
    x = _inputs(rng, precision)
    x["w"][:100] = [1.0, 0.0, 0.0]   # exactly grazing
    out = call_device(
        runtime, ["microfacet_ggx.h"],
        "d = ggx_d(wm, ax, ay); g1 = smith_g1(w, ax, ay); g2 = smith_g2(w, v, ax, ay);"
        "pdf = ggx_vndf_pdf(w, wm, ax, ay); s = sample_ggx_vndf(w, ax, ay, u1, u2);",
        x, {"d": "real", "g1": "real", "g2": "real", "pdf": "real", "s": "real3"}, precision)
    for name, v in out.items():
        assert np.all(np.isfinite(v)), name
    assert np.all(out["s"][:, 2] >= 0)
    assert np.all((out["g1"] >= 0) & (out["g1"] <= 1)) and np.all((out["g2"] <= out["g1"] + 1e-6))


@pytest.mark.parametrize("ax,ay", [(0.05, 0.2), (0.3, 0.08), (0.6, 0.6), (1.0, 0.3),
                                   (0.01, 0.01)])
def test03_normalisation(ax, ay):
    """∫ D(m) cos θm dm = 1 (Walter 2007 eq. 4), anisotropic α."""
    m, w = _hemisphere_quadrature(np.sqrt(ax * ay))
    assert np.sum(ggx.ggx_d(m, ax, ay) * m[..., 2] * w) == pytest.approx(1.0, abs=2e-4)


@pytest.mark.parametrize("ax,ay", [(0.05, 0.2), (0.3, 0.08), (0.8, 0.5)])
@pytest.mark.parametrize("theta_v", [0.0, 40.0, 75.0, 88.0])
def test04_projected_area(ax, ay, theta_v):
    """∫ G1(v) max(0, v·m) D(m) dm = cos θv (Heitz 2014 eq. 7), i.e. the VNDF integrates
    to one."""
    v = np.array([np.sin(np.radians(theta_v)) * np.cos(0.7),
                  np.sin(np.radians(theta_v)) * np.sin(0.7), np.cos(np.radians(theta_v))])
    m, w = _hemisphere_quadrature(np.sqrt(ax * ay), 600, 600)
    lhs = np.sum(ggx.smith_g1(v, ax, ay) * np.maximum(dot(m, v), 0) * ggx.ggx_d(m, ax, ay) * w)
    assert lhs == pytest.approx(v[2], abs=5e-4)


def _theta_warp(alpha, u):
    """θ(u) = atan(α tan(πu/2)) and dθ/du: cells of equal u hold comparable GGX mass."""
    t = np.tan(0.5 * np.pi * u)
    return np.arctan(alpha * t), alpha * 0.5 * np.pi * (1 + t * t) / (1 + (alpha * t) ** 2)


def _chi2_vndf(samples, w, ax, ay, n_theta=40, n_phi=80, sub=8):
    """Pearson χ² p-value of samples against ggx_vndf_pdf on a (u(θ), φ) grid with θ warped
    by the lobe width, so that no cell hides the whole peak; cells expecting fewer than 5
    samples are pooled (pbrt-v4 / Mitsuba 3 harness)."""
    alpha = np.sqrt(ax * ay)
    n = len(samples)
    theta = np.arccos(np.clip(samples[:, 2], 0, 1))
    u = 2 / np.pi * np.arctan(np.tan(theta) / alpha)
    ph = np.mod(np.arctan2(samples[:, 1], samples[:, 0]), 2 * np.pi)
    it = np.minimum((u * n_theta).astype(int), n_theta - 1)
    ip = np.minimum((ph / (2 * np.pi) * n_phi).astype(int), n_phi - 1)
    observed = np.bincount(it * n_phi + ip, minlength=n_theta * n_phi).astype(float)
    # expected counts: Gauss-Legendre (sub nodes) in u and φ inside every cell
    x, wx = np.polynomial.legendre.leggauss(sub)
    x, wx = 0.5 * (x + 1), 0.5 * wx
    uu = ((np.arange(n_theta)[:, None] + x[None, :]) / n_theta).ravel()
    pp = ((np.arange(n_phi)[:, None] + x[None, :]) / n_phi * 2 * np.pi).ravel()
    th, dth = _theta_warp(alpha, uu)
    TH, PH = np.meshgrid(th, pp, indexing="ij")
    m = np.stack([np.sin(TH) * np.cos(PH), np.sin(TH) * np.sin(PH), np.cos(TH)], -1)
    wu = (np.tile(wx, n_theta) / n_theta) * dth * np.sin(th)
    wp = np.tile(wx, n_phi) / n_phi * 2 * np.pi
    dens = ggx.ggx_vndf_pdf(w, m, ax, ay) * wu[:, None] * wp[None, :]
    expected = dens.reshape(n_theta, sub, n_phi, sub).sum(axis=(1, 3)).ravel() * n
    order = np.argsort(expected)
    exp_s, obs_s = expected[order], observed[order]
    low = np.cumsum(exp_s) < 5  # pool the low-expectation tail into one cell
    pooled_e, pooled_o = exp_s[low].sum(), obs_s[low].sum()
    e = np.concatenate([exp_s[~low], [pooled_e]])
    o = np.concatenate([obs_s[~low], [pooled_o]])
    keep = e > 0
    assert o[~keep].sum() == 0, "samples fell where the pdf is zero"
    chi2 = np.sum((o[keep] - e[keep]) ** 2 / e[keep])
    dof = keep.sum() - 1
    return stats.chi2.sf(chi2, dof)


CHI2_CASES = [((0.3, 0.1), 50.0), ((0.05, 0.05), 10.0), ((0.8, 0.2), 80.0), ((0.5, 0.5), 0.0),
              ((0.002, 0.01), 60.0)]


@pytest.mark.parametrize("backend", ["numpy", "opencl"])
def test05_vndf_sampler_chi2(backend, rng, request):
    """Visible normals drawn by sample_ggx_vndf follow ggx_vndf_pdf (1% level, Šidák-
    corrected over the cases)."""
    n = 200_000
    significance = 1 - (1 - 0.01) ** (1 / len(CHI2_CASES))
    for (ax, ay), theta in CHI2_CASES:
        w = np.array([np.sin(np.radians(theta)) * np.cos(1.1),
                      np.sin(np.radians(theta)) * np.sin(1.1), np.cos(np.radians(theta))])
        u1, u2 = rng.random(n), rng.random(n)
        if backend == "numpy":
            s = ggx.sample_ggx_vndf(w, ax, ay, u1, u2)
        else:
            rt = request.getfixturevalue("runtime")
            s = call_device(rt, ["microfacet_ggx.h"], "s = sample_ggx_vndf(w, ax, ay, u1, u2);",
                            {"w": np.tile(w, (n, 1)), "ax": np.full(n, ax),
                             "ay": np.full(n, ay), "u1": u1, "u2": u2}, {"s": "real3"},
                            "float32")["s"].astype(np.float64)
            s /= np.linalg.norm(s, axis=1)[:, None]
        pval = _chi2_vndf(s, w, ax, ay)
        assert pval > significance, f"α=({ax},{ay}) θ={theta}: p = {pval:.3g}"


def test06_chi2_detects_a_wrong_sampler(rng):
    """The harness has teeth: samples for α = 0.3 tested against α = 0.33 are rejected."""
    n = 200_000
    w = np.array([0.5, 0.2, np.sqrt(1 - 0.29)])
    s = ggx.sample_ggx_vndf(w, 0.3, 0.3, rng.random(n), rng.random(n))
    assert _chi2_vndf(s, w, 0.33, 0.33) < 1e-6


def test_xyz_forms_match_twins(runtime, precision, rng):
    """ggx_d_xyz and smith_g2_over_cos_xyz (the per-pair kernels' scalar forms)."""
    from brdfgen.cl.device_call import call_device
    from brdfgen.reference import microfacet_ggx as g
    from conftest import random_alphas, random_directions
    n = 5000
    x = dict(wi=random_directions(rng, n), wo=random_directions(rng, n),
             ax=random_alphas(rng, n), ay=random_alphas(rng, n))
    x = {k: np.asarray(v).astype(precision).astype(np.float64) for k, v in x.items()}
    out = call_device(runtime, ["microfacet_ggx.h"],
                      "d = ggx_d_xyz(wi.x, wi.y, wi.z, ax, ay);"
                      "s = smith_g2_over_cos_xyz(wi.x, wi.y, wi.z, wo.x, wo.y, wo.z, ax, ay);",
                      x, {"d": "real", "s": "real"}, precision)
    rtol = 1e-4 if precision == "float32" else 1e-12
    np.testing.assert_allclose(out["d"], g.ggx_d_xyz(*x["wi"].T, x["ax"], x["ay"]), rtol=rtol)
    np.testing.assert_allclose(out["s"], g.smith_g2_over_cos_xyz(*x["wi"].T, *x["wo"].T,
                                                                 x["ax"], x["ay"]), rtol=rtol)
