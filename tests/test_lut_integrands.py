"""kernels/lut_integrands.h against its twin brdfgen/reference/lut_integrands.py, the cell
integrals against the independent adaptive reference, and their convergence."""

import numpy as np
import pytest

from brdfgen.cl.device_call import call_device
from brdfgen.lut.bake import run_cells, run_fgd
from brdfgen.reference import lut_integrands as I
from brdfgen.reference import lut_quadrature as Q
from brdfgen.lut.adaptive import reference_cell
from brdfgen.reference.microfacet_ggx import smith_g1, smith_g2
from conftest import random_directions

HDR = ["lut_integrands.h"]
KINDS = [Q.LUT_KIND_ALBEDO, Q.LUT_KIND_DFG, Q.LUT_KIND_FGD, Q.LUT_KIND_DIELECTRIC,
         Q.LUT_KIND_TIR]


def _tol(precision):
    return 1e-12 if precision == "float64" else 3e-5


def _cells(rng, n, kind):
    mu = np.concatenate([[0.0, 1.0, 0.5, 1e-3, 0.3], rng.random(n - 5) ** 2])
    alpha = np.concatenate([[0.3, 0.5, 0.0, 2e-3, 1.0], rng.random(n - 5) ** 2])
    eta = np.where(rng.random(n) < 0.5, rng.uniform(0.25, 1.0, n), rng.uniform(1.0, 3.0, n))
    eta[:5] = [0.7, 1.5, 0.9, 0.6, 1.0]
    kappa = np.where(rng.random(n) < 0.5, 0.0, rng.uniform(0.3, 10, n))
    if kind != Q.LUT_KIND_FGD:
        kappa[:] = 0.0
    return mu, alpha, eta, kappa


def test01_smith_terms_and_weights(runtime, precision, rng):
    n = 4000
    wi, wo = random_directions(rng, n), random_directions(rng, n, lower=True)
    alpha = 10 ** rng.uniform(-3, 0, n)
    c = rng.uniform(-0.2, 1.2, n)
    eta, kappa = rng.uniform(0.2, 3, n), np.where(rng.random(n) < 0.5, 0.0, rng.uniform(0, 8, n))
    body = """g2 = smith_g2_over_cos_i(wi, wo, al); g1 = smith_g1_over_cos_i(wi, al);
              fc = schlick_weight(c); f = lut_fresnel(clamp(c, (real)0, (real)1), eta, kappa);"""
    got = call_device(runtime, HDR, body, dict(wi=wi, wo=wo, al=alpha, c=c, eta=eta, kappa=kappa),
                      dict(g2="real", g1="real", fc="real", f="real"), precision)
    want = dict(g2=I.smith_g2_over_cos_i(wi, wo, alpha), g1=I.smith_g1_over_cos_i(wi, alpha),
                fc=I.schlick_weight(c), f=I.lut_fresnel(np.clip(c, 0, 1), eta, kappa))
    for k, v in want.items():
        np.testing.assert_allclose(got[k], v, rtol=_tol(precision), atol=_tol(precision),
                                   err_msg=k)
    # the closed forms are the Smith terms of microfacet_ggx divided by |cos θi|
    zi = np.abs(wi[:, 2])
    ok = zi > 1e-3
    np.testing.assert_allclose((want["g2"] * zi)[ok], smith_g2(wi, wo, alpha, alpha)[ok],
                               rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose((want["g1"] * zi)[ok], smith_g1(wi, alpha, alpha)[ok],
                               rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(want["fc"], (1 - np.clip(c, 0, 1)) ** 5, rtol=1e-13, atol=1e-16)


@pytest.mark.parametrize("kind", KINDS)
def test02_integrand_and_limit(runtime, precision, rng, kind):
    n = 3000
    mu, alpha, eta, kappa = _cells(rng, n, kind)
    wi = Q.lut_incident(mu)
    h = random_directions(rng, n, grazing_fraction=0.1)
    body = f"""real2 g = lut_integrand({kind}, wi, h, al, eta, kappa); g0 = g.x; g1 = g.y;
               real2 s = lut_smooth_limit({kind}, mu, eta, kappa); s0 = s.x; s1 = s.y;"""
    got = call_device(runtime, HDR, body, dict(wi=wi, h=h, al=alpha, eta=eta, kappa=kappa, mu=mu),
                      {k: "real" for k in ("g0", "g1", "s0", "s1")}, precision)
    g0, g1 = I.lut_integrand(kind, wi, h, alpha, eta, kappa)
    s0, s1 = I.lut_smooth_limit(kind, mu, eta, kappa)
    scale = np.maximum(1.0, np.abs(g0) + np.abs(g1))   # G2/μ reaches 2/α
    for k, v in dict(g0=g0, g1=g1, s0=s0, s1=s1).items():
        np.testing.assert_allclose(got[k] / (scale if k[0] == "g" else 1.0),
                                   v / (scale if k[0] == "g" else 1.0), rtol=0,
                                   atol=_tol(precision) * 10, err_msg=k)


@pytest.mark.parametrize("kind", KINDS + [Q.LUT_KIND_DIELECTRIC_RT])
def test03_cell_integral_kernel_matches_twin(runtime, precision, rng, kind):
    mu, alpha, eta, kappa = _cells(rng, 60, kind)
    x, w = Q.lut_rule(8)
    got = run_cells(kind, mu, alpha, eta, kappa, 8, precision)
    want = I.lut_cell_integral(kind, mu, alpha, eta, kappa, x, w)
    tol = np.full(mu.shape, 1e-12 if precision == "float64" else 2e-5)
    if kind == Q.LUT_KIND_DIELECTRIC_RT and precision == "float64":
        # μ = 0, η < 1 is the critical angle, where 1 − F grows as the square root of the
        # distance to it: the two evaluations' last-bit differences of c = wi·h next to
        # that edge reach about 1e-11 (tests/test_lut_bake.py test03)
        tol[(mu == 0.0) & (eta < 1.0)] = 1e-9
    for g, v in zip(got, want):
        np.testing.assert_array_less(np.abs(g - v), tol)


def test04_legendre_accumulate(runtime, precision, rng):
    n = 500
    x, wt = rng.uniform(-1, 1, n), rng.random(n)
    body = (f"real m[{I.LUT_FGD_MOMENTS}]; for (int k = 0; k < {I.LUT_FGD_MOMENTS}; ++k) "
            "m[k] = 0; lut_legendre_accumulate(x, wt, m);"
            + "".join(f"m{k} = m[{k}];" for k in range(I.LUT_FGD_MOMENTS)))
    got = call_device(runtime, HDR, body, dict(x=x, wt=wt),
                      {f"m{k}": "real" for k in range(I.LUT_FGD_MOMENTS)}, precision)
    want = I.lut_legendre_accumulate(x[:, None], wt[:, None])
    np.testing.assert_allclose(np.stack([got[f"m{k}"] for k in range(I.LUT_FGD_MOMENTS)], -1),
                               want, rtol=0, atol=_tol(precision) * 10)


def test05_fgd_moment_path(runtime, precision, rng):
    """lut_fgd_pair_weights + lut_fgd_cells (kernels) against lut_cell_moments,
    lut_fgd_weights, lut_fgd_from_weights (twin) and against the direct FGD integral."""
    n = 40
    mu, alpha, eta, kappa = _cells(rng, n, Q.LUT_KIND_FGD)
    got = run_fgd(mu, alpha, eta, kappa, np.arange(n), 8, precision)
    x, w = Q.lut_rule(8)
    c_x, c_w = I.lut_fgd_c_rule()
    omega = I.lut_fgd_weights(I.lut_cell_moments(mu, alpha, x, w), c_x, c_w)
    via = I.lut_fgd_from_weights(omega, c_x, eta, kappa)
    direct = I.lut_cell_integral(Q.LUT_KIND_FGD, mu, alpha, eta, kappa, x, w)[0]
    twin = np.where(Q.lut_uses_tir(Q.LUT_KIND_FGD, eta, kappa) | ~(alpha > 0), direct, via)
    tol = 1e-12 if precision == "float64" else 2e-5
    np.testing.assert_allclose(got, twin, rtol=0, atol=tol)
    # the 32-node rule in c reproduces the direct integral of F
    np.testing.assert_allclose(twin, direct, rtol=0, atol=1e-7)
    # moment 0 is the F = 1 albedo
    e = I.lut_cell_integral(Q.LUT_KIND_ALBEDO, mu, alpha, 1.5, 0.0, x, w)[0]
    np.testing.assert_allclose(I.lut_cell_moments(mu, alpha, x, w)[:, 0], e, atol=1e-14)


# cells where the adaptive reference is quick (0.03-0.8 s each); kind, μ, α, η, κ
REFERENCE_CELLS = [
    (Q.LUT_KIND_ALBEDO, 0.5, 0.3, 1.5, 0.0), (Q.LUT_KIND_ALBEDO, 0.05, 0.1, 1.5, 0.0),
    (Q.LUT_KIND_DFG, 0.3, 0.4, 1.5, 0.0), (Q.LUT_KIND_FGD, 0.3, 0.2, 0.1, 3.0),
    (Q.LUT_KIND_FGD, 0.6, 0.3, 0.7, 0.0), (Q.LUT_KIND_DIELECTRIC, 0.7, 0.5, 0.5, 0.0),
    (Q.LUT_KIND_DIELECTRIC, 0.1, 0.05, 2.5, 0.0), (Q.LUT_KIND_TIR, 0.3, 0.2, 0.6, 0.0),
]


@pytest.fixture(scope="module")
def references():
    return [np.array(reference_cell(*c)) for c in REFERENCE_CELLS]


def test06_cells_match_the_adaptive_reference(references):
    """The kernels' rule against scipy cubature over directions with the BRDF twins."""
    for cell, ref in zip(REFERENCE_CELLS, references):
        kind, mu, alpha, eta, kappa = cell
        got = np.array([v[0] for v in run_cells(kind, [mu], [alpha], [eta], [kappa], 12)])
        assert np.max(np.abs(got - ref)) < 1e-6, (cell, got, ref)


def test07_convergence_rate(references):
    """Between breakpoints the integrands are analytic: doubling the Gauss order from 6 to
    12 cuts the error by orders of magnitude (spectral), not by the 4-8x of a rule on a
    kinked integrand."""
    for cell, ref in zip(REFERENCE_CELLS, references):
        kind, mu, alpha, eta, kappa = cell
        err = []
        for order in (6, 12):
            got = np.array([v[0] for v in run_cells(kind, [mu], [alpha], [eta], [kappa], order)])
            err.append(np.max(np.abs(got - ref)))
        assert err[1] < 1e-6 and err[1] < 1e-2 * err[0] + 1e-9, (cell, err)


def test08_exit_cells_and_the_matched_interface(runtime, precision, rng):
    """The dielectric_rt cells' incident cosine and smooth limit, and the index-matched
    transmission term, against their twins; the limits they are written for hold."""
    n = 3000
    mu = np.concatenate([[0.0, 0.0, 0.0, 1.0], rng.random(n - 4) ** 2])
    eta = np.concatenate([[0.5, 1.0, 2.0, 0.5], rng.uniform(0.25, 4.0, n - 4)])
    eta[rng.random(n) < 0.1] = 1.0
    wi = random_directions(rng, n, grazing_fraction=0.1)
    alpha = 10 ** rng.uniform(-3, 0, n)
    body = """c = lut_exit_incident_cosine(mu, eta); real2 s = lut_exit_smooth_limit(mu, eta);
              s0 = s.x; s1 = s.y; m = lut_matched_g2_over_cos_i(wi, al);"""
    got = call_device(runtime, HDR, body, dict(mu=mu, eta=eta, wi=wi, al=alpha),
                      {k: "real" for k in ("c", "s0", "s1", "m")}, precision)
    s0, s1 = I.lut_exit_smooth_limit(mu, eta)
    want = dict(c=I.lut_exit_incident_cosine(mu, eta), s0=s0, s1=s1,
                m=I.lut_matched_g2_over_cos_i(wi, alpha))
    for k, v in want.items():
        scale = np.maximum(1.0, np.abs(v))               # 1/si reaches 1/α
        np.testing.assert_allclose(got[k] / scale, v / scale, rtol=0,
                                   atol=_tol(precision) * 10, err_msg=k)
    # μ = 0: the critical angle (F = 1) for η < 1, grazing (F = 1) for η > 1, no interface
    # (F = 0) for η = 1; elsewhere the Fresnel reflectance at the incident cosine
    np.testing.assert_array_equal(s0[:3], [1.0, 0.0, 1.0])
    np.testing.assert_allclose(want["c"][:4], [np.sqrt(0.75), 0.0, 0.0, 1.0], rtol=1e-15)
    from brdfgen.reference.fresnel import fresnel_dielectric
    # (fresnel_dielectric takes g from c, which rounds near the critical angle: 1e-11)
    inner = mu > 1e-3
    np.testing.assert_allclose(s0[inner], fresnel_dielectric(want["c"][inner], eta[inner]),
                               rtol=0, atol=1e-9)
    # the matched term is G2(wi, −wi)/|cos θi| wherever the general form is defined
    ok = np.abs(wi[:, 2]) > 1e-3
    np.testing.assert_allclose(want["m"][ok], I.smith_g2_over_cos_i(wi, -wi, alpha)[ok],
                               rtol=1e-12)

