"""One rough interface: kernel vs twin, reciprocity, energy, the BTDF's η² factor."""

import numpy as np
import pytest

from brdfgen.cl.device_call import call_device
from brdfgen.reference import microfacet_ggx as ggx
from brdfgen.reference import microfacet_interface as mi
from brdfgen.reference.frame import half_vector, reflect, refract
from conftest import hemisphere_quadrature, random_alphas, random_directions

N = 20000


def _inputs(rng, precision, lower=False):
    """Random pairs; a share sit on the specular peak: reflected about a VNDF-sampled
    microfacet, or with ``lower`` refracted through it (so the BTDF is exercised)."""
    wi = random_directions(rng, N)
    wo = random_directions(rng, N, lower=lower)
    ax, ay = random_alphas(rng, N), random_alphas(rng, N)
    eta = 10.0 ** rng.uniform(-0.6, 0.6, N)
    m = N // 2 if lower else N // 4
    wm = ggx.sample_ggx_vndf(wi[:m], ax[:m], ay[:m], rng.random(m), rng.random(m))
    if lower:
        ok, wt = refract(wi[:m], wm, eta[:m])
        wo[:m] = np.where(ok[:, None], wt, wo[:m])
    else:
        wo[:m] = reflect(wi[:m], wm)
    wo[:m] /= np.linalg.norm(wo[:m], axis=1)[:, None]
    k = np.where(rng.random(N) < 0.5, 0.0, 10.0 ** rng.uniform(-2, 1, N))
    phi = rng.uniform(-np.pi, np.pi, N)
    x = dict(wi=wi, wo=wo, ax=ax, ay=ay, eta=eta, k=k, cp=np.cos(phi), sp=np.sin(phi))
    return {key: np.asarray(v).astype(precision).astype(np.float64) for key, v in x.items()}


def test01_reflection_kernel_matches_twin(runtime, precision, rng):
    x = _inputs(rng, precision)
    out = call_device(
        runtime, ["microfacet_interface.h"],
        "real3 wm; dg = microfacet_reflection_dg(wi, wo, ax, ay, &wm);"
        "f = microfacet_reflection_brdf(wi, wo, ax, ay, eta, k);"
        "rgb = interface_reflection_rgb(wi, wo, ax, ay, cp, sp, (real3)(eta, eta * R(1.1), eta),"
        " (real3)(k, k, k * R(0.5)));",
        x, {"dg": "real", "f": "real", "rgb": "real3"}, precision)
    f32 = precision == "float32"
    rtol = 1e-3 if f32 else 1e-10
    dg_ref, _ = mi.microfacet_reflection_dg(x["wi"], x["wo"], x["ax"], x["ay"])
    np.testing.assert_allclose(out["dg"], dg_ref, rtol=rtol, atol=1e-30)
    f_ref = mi.microfacet_reflection_brdf(x["wi"], x["wo"], x["ax"], x["ay"], x["eta"], x["k"])
    np.testing.assert_allclose(out["f"], f_ref, rtol=rtol, atol=1e-30)
    eta3 = np.stack([x["eta"], x["eta"] * 1.1, x["eta"]], -1)
    k3 = np.stack([x["k"], x["k"], x["k"] * 0.5], -1)
    rgb_ref = mi.interface_reflection_rgb(x["wi"], x["wo"], x["ax"], x["ay"], x["cp"], x["sp"],
                                          eta3, k3)
    # relative error scales with D's sensitivity to wm, largest for α → 1e-4
    # (|∂ ln D/∂wm| ~ 1/α), so the sharpest lobes get a looser bound.  The half vector is
    # summed in the surface frame before it is turned into the layer's (exact where wi + wo
    # cancels); turning wi and wo first measured up to 1.7e3 here in float32, now 3.4e-2.
    sharp = np.minimum(x["ax"], x["ay"]) < 1e-2
    np.testing.assert_allclose(out["rgb"][~sharp], rgb_ref[~sharp], rtol=5e-3 if f32 else 1e-8,
                               atol=1e-30)
    np.testing.assert_allclose(out["rgb"][sharp], rgb_ref[sharp], rtol=0.1 if f32 else 1e-6,
                               atol=1e-30)


def test02_btdf_kernel_matches_twin(runtime, precision, rng):
    x = _inputs(rng, precision, lower=True)
    out = call_device(runtime, ["microfacet_interface.h"],
                      "ft = dielectric_btdf(wi, wo, ax, ay, eta);", x, {"ft": "real"}, precision)
    ref = mi.dielectric_btdf(x["wi"], x["wo"], x["ax"], x["ay"], x["eta"])
    f32 = precision == "float32"
    sharp = np.minimum(x["ax"], x["ay"]) < 1e-2
    # float32: the generalised half vector η_i wi + η_o wo cancels for η → 1 and grazing
    # pairs, so a few pairs lose two digits
    np.testing.assert_allclose(out["ft"][~sharp], ref[~sharp], rtol=3e-2 if f32 else 1e-8,
                               atol=1e-30)
    pos = (ref > 0) & ~sharp
    assert np.median(np.abs(out["ft"][pos] / ref[pos] - 1)) < (1e-5 if f32 else 1e-12)
    assert np.all(np.isfinite(out["ft"])) and np.all(out["ft"] >= 0)
    assert np.count_nonzero(ref) > N // 4   # the test exercises real transmission pairs


def test03_finite_and_nonnegative(runtime, precision, rng):
    x = _inputs(rng, precision, lower=True)
    x["wi"][:50] = [1.0, 0.0, 0.0]
    out = call_device(
        runtime, ["microfacet_interface.h"],
        "f = microfacet_reflection_brdf(wi, wo, ax, ay, eta, k);"
        "ft = dielectric_btdf(wi, wo, ax, ay, eta);", x, {"f": "real", "ft": "real"}, precision)
    for name, v in out.items():
        assert np.all(np.isfinite(v)) and np.all(v >= 0), name


def test04_reflection_reciprocity(rng):
    x = _inputs(rng, "float64")
    eta3, k3 = np.stack([x["eta"]] * 3, -1), np.stack([x["k"]] * 3, -1)
    a = mi.interface_reflection_rgb(x["wi"], x["wo"], x["ax"], x["ay"], x["cp"], x["sp"], eta3, k3)
    b = mi.interface_reflection_rgb(x["wo"], x["wi"], x["ax"], x["ay"], x["cp"], x["sp"], eta3, k3)
    # wi·wm and wo·wm differ by rounding only; D (peaks of 1e11 at α = 1e-4) and Fresnel
    # near the critical angle (η < 1, unbounded slope) amplify it, hence two tolerances.
    near_tir = (x["eta"] < 1) & (x["k"] < 1)   # weakly absorbing: a TIR-like steep edge
    np.testing.assert_allclose(a[~near_tir], b[~near_tir], rtol=1e-9, atol=0)
    np.testing.assert_allclose(a[near_tir], b[near_tir], rtol=1e-5, atol=0)


def test05_btdf_generalised_reciprocity(rng):
    """Veach 1997 eq. 5.14: f_t(wi→wo) / η_o² = f_t(wo→wi) / η_i² in radiance form."""
    x = _inputs(rng, "float64", lower=True)
    a = mi.dielectric_btdf(x["wi"], x["wo"], x["ax"], x["ay"], x["eta"])
    b = mi.dielectric_btdf(x["wo"], x["wi"], x["ax"], x["ay"], x["eta"])
    eta_side = lambda w: np.where(w[:, 2] < 0, x["eta"], 1.0)  # noqa: E731
    # 2e-6: the generalised half vector η_i wi + η_o wo cancels for η → 1 and grazing
    # pairs even in float64 (the twin computes both orders independently)
    np.testing.assert_allclose(a / eta_side(x["wo"]) ** 2, b / eta_side(x["wi"]) ** 2,
                               rtol=2e-6, atol=0)
    assert np.count_nonzero(a) > N // 4


def _albedo_quadrature(f, wi, n=500):
    """∫ f(wi, wo) cos θo dωo by a product rule on (cos θo, φo) (midpoint, fine grid)."""
    c = (np.arange(n) + 0.5) / n
    p = (np.arange(2 * n) + 0.5) / (2 * n) * 2 * np.pi
    C, P = np.meshgrid(c, p, indexing="ij")
    s = np.sqrt(1 - C * C)
    wo = np.stack([s * np.cos(P), s * np.sin(P), C], -1)
    return np.sum(f(wi, wo) * C[..., None] if f(wi, wo[:1, :1]).ndim == 3 else f(wi, wo) * C) \
        * (1.0 / n) * (np.pi / n)


@pytest.mark.parametrize("alpha", [(0.2, 0.3), (0.5, 0.2), (1.0, 1.0)])
@pytest.mark.parametrize("theta", [0.0, 45.0, 80.0])
def test06_reflection_albedo(alpha, theta, rng):
    """Directional albedo ≤ 1, and the quadrature of f agrees with the VNDF estimator
    E[F G2/G1] (two independent code paths)."""
    ax, ay = alpha
    wi = np.array([np.sin(np.radians(theta)), 0.0, np.cos(np.radians(theta))])
    eta, k = 0.2, 3.0      # a bright conductor
    quad = _albedo_quadrature(lambda a, b: mi.microfacet_reflection_brdf(a, b, ax, ay, eta, k), wi)
    n = 400_000
    wm = ggx.sample_ggx_vndf(wi, ax, ay, rng.random(n), rng.random(n))
    wo = reflect(wi, wm)
    from brdfgen.reference.fresnel import fresnel_conductor
    est = np.where(wo[:, 2] > 0, fresnel_conductor(np.sum(wi * wm, -1), eta, k)
                   * ggx.smith_g2(wi, wo, ax, ay) / ggx.smith_g1(wi, ax, ay), 0.0)
    assert quad <= 1.0 and est.mean() <= 1.0
    assert quad == pytest.approx(est.mean(), abs=4 * est.std() / np.sqrt(n) + 2e-3)


@pytest.mark.parametrize("eta", [1.5, 1 / 1.5])
@pytest.mark.parametrize("alpha", [0.05, 0.3])
def test07_dielectric_energy(eta, alpha, rng):
    """Reflected and transmitted flux at normal incidence: the quadrature of the BRDF and of
    the radiance-form BTDF each equal the VNDF estimator E[F G2/G1], E[(1−F) G2/G1] (an
    independent code path: sample a microfacet, reflect or refract through it); r + t ≤ 1;
    r ≈ ((η−1)/(η+1))² for a smooth-ish interface.  The radiance-form BTDF conserves flux
    for fixed wi: its (η_o/η_i)² factor is undone by the solid-angle compression
    dωt cos θt = (η_i/η_o)² dωi cos θi, so no factor appears here."""
    wi = np.array([0.0, 0.0, 1.0])
    up, dw = hemisphere_quadrature(alpha, 500, 256)
    down = up * np.array([1, 1, -1])
    r = np.sum(mi.microfacet_reflection_brdf(wi, up, alpha, alpha, eta, 0.0) * up[..., 2] * dw)
    t = np.sum(mi.dielectric_btdf(wi, down, alpha, alpha, eta) * up[..., 2] * dw)
    n = 400_000
    wm = ggx.sample_ggx_vndf(wi, alpha, alpha, rng.random(n), rng.random(n))
    from brdfgen.reference.fresnel import fresnel_dielectric
    f = fresnel_dielectric(np.sum(wi * wm, -1), eta)
    g1 = ggx.smith_g1(wi, alpha, alpha)
    wr = reflect(wi, wm)
    ok, wt = refract(wi, wm, eta)
    est_r = np.where(wr[:, 2] > 0, f * ggx.smith_g2(wi, wr, alpha, alpha) / g1, 0.0)
    est_t = np.where(ok & (wt[:, 2] < 0), (1 - f) * ggx.smith_g2(wi, wt, alpha, alpha) / g1, 0.0)
    for quad, est in ((r, est_r), (t, est_t)):
        assert quad == pytest.approx(est.mean(), abs=4 * est.std() / np.sqrt(n) + 1e-3)
    assert r + t <= 1.0 + 1e-4
    if alpha < 0.1:
        assert r == pytest.approx(((eta - 1) / (eta + 1)) ** 2, rel=0.02)
        assert r + t == pytest.approx(1.0, abs=5e-3)


def test_interface_fresnel_rgb_kernel_matches_twin(runtime, precision, rng):
    """The RGB Fresnel of an interface (per-channel dielectric, grey dielectric with one
    evaluation, conductor), the factor interface_reflection_rgb and the row kernel use."""
    n = 3000
    c = rng.uniform(0.0, 1.0, n)
    eta = 10.0 ** rng.uniform(-0.4, 0.6, (n, 3))
    grey = rng.random(n) < 0.3
    eta[grey] = eta[grey, :1]
    k = np.where(rng.random((n, 1)) < 0.5, 0.0, 10.0 ** rng.uniform(-2, 1, (n, 3)))
    out = call_device(runtime, ["microfacet_interface.h"],
                      "f = interface_fresnel_rgb(c, eta, k);", dict(c=c, eta=eta, k=k),
                      {"f": "real3"}, precision)
    want = mi.interface_fresnel_rgb(c, eta, k)
    np.testing.assert_allclose(out["f"], want, rtol=2e-4 if precision == "float32" else 1e-12,
                               atol=1e-6 if precision == "float32" else 1e-14)


def test_xyz_forms_match_twins(runtime, precision, rng):
    """The scalar forms the per-pair kernels use (microfacet_reflection_dg_xyz with turned
    GGX axes, interface_reflection_rgb_xyz per Fresnel case) against their twins."""
    x = _inputs(rng, precision)
    rtol = 5e-3 if precision == "float32" else 1e-8
    wide = np.minimum(x["ax"], x["ay"]) >= 1e-2
    for case in (mi.FRESNEL_CASE_DIELECTRIC, mi.FRESNEL_CASE_CONDUCTOR,
                 mi.FRESNEL_CASE_DIELECTRIC_RGB):
        out = call_device(
            runtime, ["microfacet_interface.h"],
            "real3 h = half_vector(wi, wo); dg = microfacet_reflection_dg_xyz(wi.x, wi.y,"
            " wi.z, wo.x, wo.y, wo.z, h.x, h.y, h.z, ax, ay, cp, sp);"
            "real r, g, b; interface_reflection_rgb_xyz(wi.x, wi.y, wi.z, wo.x, wo.y, wo.z,"
            f" h.x, h.y, h.z, ax, ay, cp, sp, eta, eta * R(1.1), eta, k, k, k, {case}, &r,"
            " &g, &b);"
            "rgb = (real3)(r, g, b);",
            x, {"dg": "real", "rgb": "real3"}, precision)
        h = half_vector(x["wi"], x["wo"])
        dg = mi.microfacet_reflection_dg_xyz(*x["wi"].T, *x["wo"].T, *h.T, x["ax"], x["ay"],
                                             x["cp"], x["sp"])
        np.testing.assert_allclose(out["dg"][wide], dg[wide], rtol=rtol, atol=1e-30)
        k = x["k"] if case == mi.FRESNEL_CASE_CONDUCTOR else 0.0 * x["k"]
        want = mi.interface_reflection_rgb_xyz(*x["wi"].T, *x["wo"].T, *h.T, x["ax"], x["ay"],
                                               x["cp"], x["sp"], x["eta"], x["eta"] * 1.1,
                                               x["eta"], k, k, k, case)
        if case == mi.FRESNEL_CASE_DIELECTRIC:   # one IOR: the red channel's for all three
            want = (want[0], want[0], want[0])
        np.testing.assert_allclose(out["rgb"][wide], np.stack(want, -1)[wide], rtol=rtol,
                                   atol=1e-30)
