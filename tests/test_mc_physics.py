"""The Monte Carlo reference against exact results: a single interface, lossless and
smooth-coat closed forms, index-matched coats, opaque media, reciprocity, the 1/√N law,
and the two estimators (pointwise NEE/MIS and forward walk) against each other."""

import warnings

import numpy as np
import pytest

import brdfgen
from brdfgen.conventions import spherical_to_direction as sph
from brdfgen.montecarlo import mc_albedo, mc_evaluate, mc_lobe
from brdfgen.reference.fresnel import fresnel_conductor, fresnel_dielectric

AU = {"type": "conductor", "ior": "Au", "alpha": [0.3, 0.1], "rotation_deg": 30}
MIRROR = {"type": "conductor", "ior": [1e-4] * 3, "k": [1e3] * 3, "alpha": 1e-3}  # F ≈ 1
COATED_GOLD = {"layers": [
    {"type": "dielectric", "ior": 1.5, "alpha": [0.1, 0.05], "rotation_deg": 20},
    {"type": "medium", "thickness": 0.5, "sigma_a": [0.2, 0.5, 1.0], "sigma_s": 0.5, "g": 0.6},
    AU]}


def _material(d):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")       # α below ALPHA_MIN warnings do not matter here
        return brdfgen.Material.from_dict(d)


def _grid(n_mu=256, n_phi=512):
    """Gauss-Legendre in cos θ, midpoint in φ over the upper hemisphere: nodes, dω."""
    x, wx = np.polynomial.legendre.leggauss(n_mu)
    mu, wmu = 0.5 * (x + 1), 0.5 * wx
    phi = (np.arange(n_phi) + 0.5) * 2 * np.pi / n_phi
    m, p = np.meshgrid(mu, phi, indexing="ij")
    s = np.sqrt(1 - m * m)
    return np.stack([s * np.cos(p), s * np.sin(p), m], -1), wmu[:, None] * (2 * np.pi / n_phi)


def _analytic_albedo(material, wi, n_mu=256, n_phi=512):
    wo, dw = _grid(n_mu, n_phi)
    f = brdfgen.evaluate(material, wi, wo, backend="numpy")
    return np.sum(f * (wo[..., 2] * dw)[..., None], axis=(0, 1))


@pytest.mark.parametrize("layer", [AU, {"type": "dielectric", "ior": 1.5, "alpha": [0.2, 0.3],
                                        "rotation_deg": -40}], ids=["gold", "glass"])
def test01_single_interface_matches_analytic_brdf(runtime, layer):
    """One interface: the forward walk's albedo and binned lobe equal the analytic
    microfacet BRDF (brdfgen.evaluate) integrated by quadrature; mc_evaluate is exact."""
    m = _material({"layers": [layer]})
    wi = sph(np.radians(40), 0.7)
    a = mc_albedo(m, wi, samples=200000, seed=11)
    exact = _analytic_albedo(m, wi)
    z = (a["total"] - exact) / a["total_se"]
    assert np.all(np.abs(z) < 4.5), (a["total"], exact, a["total_se"])
    np.testing.assert_array_equal(a["by_depth"][0], a["total"])
    # binned lobe: bin averages of f cos θo against quadrature inside each bin
    n_t, n_p = 6, 12
    lobe = mc_lobe(m, wi, n_t, n_p, samples=200000, seed=12)
    sub = 24
    mu_e = np.cos(lobe["theta_edges"])
    ref = np.zeros((n_t, n_p, 3))
    x, wx = np.polynomial.legendre.leggauss(sub)
    for i in range(n_t):
        mu = mu_e[i + 1] + (mu_e[i] - mu_e[i + 1]) * 0.5 * (x + 1)
        wmu = (mu_e[i] - mu_e[i + 1]) * 0.5 * wx
        for j in range(n_p):
            phi = lobe["phi_edges"][j] + (np.arange(sub) + 0.5) / sub * (2 * np.pi / n_p)
            mm, pp = np.meshgrid(mu, phi, indexing="ij")
            s = np.sqrt(1 - mm * mm)
            wo = np.stack([s * np.cos(pp), s * np.sin(pp), mm], -1)
            f = brdfgen.evaluate(m, wi, wo, backend="numpy")
            dw = (wmu[:, None] * (2 * np.pi / n_p / sub) * mm)[..., None]
            ref[i, j] = np.sum(f * dw, axis=(0, 1)) / lobe["solid_angle"][i, j]
    ok = lobe["stderr"] > 0
    zl = (lobe["values"] - ref)[ok] / lobe["stderr"][ok]
    assert np.count_nonzero(ok) > 100
    assert np.sqrt(np.mean(zl ** 2)) < 1.3 and np.max(np.abs(zl)) < 5.5
    assert np.all(ref[~ok] < 1e-3)
    # the pointwise estimator of a single interface is the analytic BRDF, with no error
    wo = sph(np.radians([10.0, 35.0, 70.0]), [0.0, 2.0, 4.0])
    f, se = mc_evaluate(m, wi, wo, samples=64)
    np.testing.assert_allclose(f, brdfgen.evaluate(m, wi, wo, backend="numpy"), rtol=1e-14)
    assert np.all(se == 0)


@pytest.mark.parametrize("theta", [0.0, 30.0, 60.0])
def test02_white_furnace_smooth_lossless(runtime, theta):
    """A nearly smooth (α = 1e-3) clear coat over a conductor with F ≈ 1 and no
    absorption reflects everything: the exact albedo is 1 (the microfacet losses vanish
    with α), and the top lobe is the dielectric Fresnel factor."""
    m = _material({"layers": [{"type": "dielectric", "ior": 1.5, "alpha": 1e-3}, MIRROR]})
    wi = sph(np.radians(theta), 1.0)
    a = mc_albedo(m, wi, samples=50000, seed=int(theta) + 1)
    assert np.all(np.abs(a["total"] - 1.0) < 2e-4), a["total"]
    F = fresnel_dielectric(np.cos(np.radians(theta)), 1.5)
    assert np.all(np.abs(a["by_depth"][0] - F) < 4.5 * a["by_depth_se"][0] + 1e-4)


def test03_smooth_coat_matches_closed_form(runtime):
    """Smooth coat | absorbing medium | conductor: per channel the lobes are exactly
    F(θ) and (1-F)² R T² / (1 - F R T²), R = conductor Fresnel at the refracted angle,
    T = exp(-σa d / cos θt), the geometric series of internal bounces."""
    sa, d = np.array([0.1, 0.5, 2.0]), 0.5
    n, k = np.array([0.2, 0.9, 1.5]), np.array([3.0, 2.5, 2.0])
    m = _material({"layers": [
        {"type": "dielectric", "ior": 1.5, "alpha": 1e-3, "rotation_deg": 30},
        {"type": "medium", "thickness": d, "sigma_a": list(sa)},
        {"type": "conductor", "ior": list(n), "k": list(k), "alpha": [1e-3, 2e-3]}]})
    for theta in (0.0, 30.0, 55.0):
        th = np.radians(theta)
        F = fresnel_dielectric(np.cos(th), 1.5)
        ct = np.sqrt(1 - (np.sin(th) / 1.5) ** 2)
        R = fresnel_conductor(ct, n / 1.5, k / 1.5)
        T = np.exp(-sa * d / ct)
        lobe1 = (1 - F) ** 2 * R * T * T / (1 - F * R * T * T)
        a = mc_albedo(m, sph(th, 1.0), samples=100000, seed=int(theta) + 5,
                      precision="float64")
        z1 = (a["by_depth"][1] - lobe1) / a["by_depth_se"][1]
        assert np.all(np.abs(z1) < 4.5), (theta, a["by_depth"][1], lobe1)
        assert np.all(np.abs(a["by_depth"][0] - F) < 4.5 * a["by_depth_se"][0])


def test04_rough_lossless_stack_only_loses(runtime):
    """Rough interfaces over an F ≈ 1 base: the albedo stays ≤ 1 and falls measurably
    below 1 by the single-scattering microfacet losses (masking and below-horizon
    reflections, which the smooth stack of test02 does not have)."""
    m = _material({"layers": [{"type": "dielectric", "ior": 1.5, "alpha": 0.15},
                              dict(MIRROR, alpha=[0.25, 0.15])]})
    for theta, seed in ((20.0, 1), (70.0, 2)):
        a = mc_albedo(m, sph(np.radians(theta), 0.0), samples=60000, seed=seed)
        assert np.all(a["total"] <= 1.0 + 3 * a["total_se"])
        assert np.all(a["total"] < 1.0 - 5 * a["total_se"]) and np.all(a["total"] > 0.7)


def test05_index_matched_coat_leaves_the_base(runtime, precision, rng):
    """A coat of IOR 1 is no interface: f = f_base · exp(-σa d (1/μi + 1/μo)) exactly,
    whatever the coat's roughness; without a medium the albedo is the base's."""
    sa, d = np.array([0.1, 0.5, 1.0]), 0.4
    coat = {"type": "dielectric", "ior": 1.0, "alpha": 0.3}
    m = _material({"layers": [coat, {"type": "medium", "thickness": d, "sigma_a": list(sa)},
                              AU]})
    base = _material({"layers": [AU]})
    wi = sph(np.radians(rng.uniform(0, 80, 8)), rng.uniform(0, 2 * np.pi, 8))
    wo = sph(np.radians(rng.uniform(0, 80, 8)), rng.uniform(0, 2 * np.pi, 8))
    f, se = mc_evaluate(m, wi, wo, samples=128, precision=precision)
    expect = brdfgen.evaluate(base, wi, wo, backend="numpy") * np.exp(
        -sa * d * (1 / wi[:, 2:3] + 1 / wo[:, 2:3]))
    np.testing.assert_allclose(f, expect, rtol=2e-5 if precision == "float32" else 1e-12)
    # two index-matched interfaces, each over its own absorbing medium
    sa2, d2 = np.array([0.4, 0.0, 0.2]), 0.7
    m2 = _material({"layers": [coat, {"type": "medium", "thickness": d, "sigma_a": list(sa)},
                               dict(coat, alpha=0.05),
                               {"type": "medium", "thickness": d2, "sigma_a": list(sa2)},
                               AU]})
    f2, _ = mc_evaluate(m2, wi, wo, samples=128, precision=precision)
    expect2 = expect * np.exp(-sa2 * d2 * (1 / wi[:, 2:3] + 1 / wo[:, 2:3]))
    np.testing.assert_allclose(f2, expect2, rtol=2e-5 if precision == "float32" else 1e-12)
    a = mc_albedo(_material({"layers": [coat, AU]}), wi[0], samples=100000, seed=3)
    b = mc_albedo(base, wi[0], samples=100000, seed=4)
    z = (a["total"] - b["total"]) / np.hypot(a["total_se"], b["total_se"])
    assert np.all(np.abs(z) < 4.5)
    assert np.all(a["by_depth"][0] == 0)          # nothing reflects off the matched coat


def test06_opaque_medium_leaves_only_the_coat(runtime):
    """σa d = 1000: nothing comes back from below, f is the coat's own reflection and
    the albedo that of the coat alone."""
    coat = {"type": "dielectric", "ior": 1.5, "alpha": [0.2, 0.1], "rotation_deg": 15}
    m = _material({"layers": [coat, {"type": "medium", "thickness": 1.0, "sigma_a": 1e3},
                              AU]})
    top = _material({"layers": [coat]})
    wi = sph(np.radians(35), 0.5)
    wo = sph(np.radians([5.0, 35.0, 60.0]), [0.5 + np.pi, 0.5 + np.pi, 2.0])
    f, se = mc_evaluate(m, wi, wo, samples=256)
    np.testing.assert_allclose(f, brdfgen.evaluate(top, wi, wo, backend="numpy"), rtol=1e-14)
    assert np.all(se == 0)
    a = mc_albedo(m, wi, samples=100000, seed=8)
    assert np.all(a["by_depth"][1] == 0) and np.all(a["count"][1] == 0)
    exact = _analytic_albedo(top, wi)
    assert np.all(np.abs(a["total"] - exact) < 4.5 * a["total_se"])


@pytest.mark.parametrize("stack", [COATED_GOLD, {"layers": [
    {"type": "dielectric", "ior": 1.4, "alpha": 0.25},
    {"type": "dielectric", "ior": 1.8, "alpha": [0.3, 0.1], "rotation_deg": 60},
    {"type": "medium", "thickness": 0.3, "sigma_a": [0.5, 0.2, 0.1]},
    {"type": "conductor", "ior": [0.3, 0.6, 1.2], "k": [4.0, 3.0, 2.5], "alpha": 0.35}]}],
    ids=["coated_gold", "two_coats"])
def test07_reciprocity(runtime, stack, rng):
    """f(wi, wo) = f(wo, wi): swapping the directions swaps the roles of the eye path and
    the virtual light (and of the η² factors), so this checks the transport."""
    m = _material(stack)
    n = 24
    wi = sph(np.radians(rng.uniform(0, 75, n)), rng.uniform(0, 2 * np.pi, n))
    wo = sph(np.radians(rng.uniform(0, 75, n)), rng.uniform(0, 2 * np.pi, n))
    f1, e1 = mc_evaluate(m, wi, wo, samples=4096, seed=1)
    f2, e2 = mc_evaluate(m, wo, wi, samples=4096, seed=2)
    z = (f1 - f2) / np.hypot(e1, e2)
    assert np.max(np.abs(z)) < 4.5
    assert abs(np.mean(z)) < 4.0 / np.sqrt(z.size) * 2   # channels are correlated
    assert 0.6 < np.sqrt(np.mean(z ** 2)) < 1.5


def test08_error_falls_as_inverse_sqrt_n(runtime):
    """The spread of independent estimates (one pair repeated: every copy is its own RNG
    stream) shrinks as N^-1/2, and the reported standard error matches the spread."""
    m = _material(COATED_GOLD)
    reps = 48
    wi = np.broadcast_to(sph(np.radians(30), 0.2), (reps, 3))
    wo = np.broadcast_to(sph(np.radians(45), 2.9), (reps, 3))
    spread, reported = [], []
    for n in (256, 4096):
        f, se = mc_evaluate(m, wi, wo, samples=n, seed=n)
        spread.append(f.std(axis=0, ddof=1))
        reported.append(se.mean(axis=0))
    slope = np.log(spread[1] / spread[0]) / np.log(16)
    assert np.all(np.abs(slope + 0.5) < 0.12), slope
    for s, r in zip(spread, reported):
        assert np.all((r / s > 0.7) & (r / s < 1.4)), r / s


def _random_stack(rng):
    n = int(rng.integers(1, 4))
    layers = []
    for i in range(n):
        alpha = list(10.0 ** rng.uniform(-2, 0, 2))
        rot = float(rng.uniform(-180, 180))
        if i == n - 1 and rng.random() < 0.6:
            layers.append({"type": "conductor", "ior": list(rng.uniform(0.1, 2.5, 3)),
                           "k": list(rng.uniform(0.5, 5.0, 3)), "alpha": alpha,
                           "rotation_deg": rot})
        else:
            layers.append({"type": "dielectric", "ior": float(rng.uniform(1.05, 2.5)),
                           "alpha": alpha, "rotation_deg": rot})
        if i < n - 1 and rng.random() < 0.6:
            layers.append({"type": "medium", "thickness": float(rng.uniform(0.05, 1.0)),
                           "sigma_a": list(rng.uniform(0, 2, 3)),
                           "sigma_s": float(rng.choice([0.0, rng.uniform(0, 2)])),
                           "g": float(rng.uniform(0, 0.9))})
    return _material({"layers": layers})


def test09_albedo_bounded_and_split_by_depth(runtime, rng):
    """Random stacks: albedo ≤ 1, the depth classes add up to the total, every exiting
    path has a class no deeper than the stack."""
    for trial in range(6):
        m = _random_stack(rng)
        wi = sph(np.radians([5.0, 45.0, 80.0]), rng.uniform(0, 2 * np.pi, 3))
        a = mc_albedo(m, wi, samples=20000, seed=trial)
        n_if = len(m.interfaces)
        assert a["by_depth"].shape == (3, n_if, 3) and a["count"].shape == (3, n_if)
        assert np.all(a["total"] <= 1.0 + 4 * a["total_se"])
        np.testing.assert_allclose(a["by_depth"].sum(axis=1), a["total"], rtol=1e-12,
                                   atol=1e-15)
        assert np.all(a["by_depth"] >= 0) and np.all(a["total_se"] >= 0)
        assert np.all(a["count"].sum(axis=1) <= 20000)


def test10_pointwise_integrates_to_the_forward_albedo(runtime):
    """Two independent estimators of one quantity: ∫ f cos θo dωo from mc_evaluate (NEE +
    MIS, by quadrature over wo) equals mc_albedo (forward walk), scattering medium and
    three interfaces included."""
    m = _material({"layers": [
        {"type": "dielectric", "ior": 1.5, "alpha": [0.45, 0.35], "rotation_deg": 20},
        {"type": "medium", "thickness": 0.3, "sigma_a": [0.2, 0.5, 1.0], "sigma_s": 1.0,
         "g": 0.6},
        {"type": "dielectric", "ior": 1.2, "alpha": 0.5},
        {"type": "conductor", "ior": "Au", "alpha": [0.6, 0.4], "rotation_deg": 45}]})
    wi = sph(np.radians(35), 0.4)
    wo, dw = _grid(14, 28)
    f, se = mc_evaluate(m, wi, wo, samples=512, seed=4)
    w = (wo[..., 2] * dw)[..., None]
    quad = np.sum(f * w, axis=(0, 1))
    quad_se = np.sqrt(np.sum((se * w) ** 2, axis=(0, 1)))
    # the grid's own error, measured on the analytic top lobe against a fine grid
    top = _material({"layers": [m.layers[0].to_dict()]})
    grid_err = np.abs(np.sum(brdfgen.evaluate(top, wi, wo, backend="numpy") * w, axis=(0, 1))
                      - _analytic_albedo(top, wi))
    a = mc_albedo(m, wi, samples=200000, seed=5)
    tol = 4.0 * np.hypot(quad_se, a["total_se"]) + 2 * grid_err
    assert np.all(np.abs(quad - a["total"]) < tol), (quad, a["total"], tol)


def test11_lobe_statistics(runtime):
    """mc_lobe shares mc_albedo's walks (same seed: identical energies), its bins add up
    to the albedo, and its per-depth covariance turns with the base's rotation."""
    rot = 30.0
    m = _material({"layers": [{"type": "dielectric", "ior": 1.0, "alpha": 0.1},
                              dict(MIRROR, alpha=[0.4, 0.1], rotation_deg=rot)]})
    wi = np.array([0.0, 0.0, 1.0])
    lobe = mc_lobe(m, wi, 16, 32, samples=1 << 17, seed=6)
    a = mc_albedo(m, wi, samples=1 << 17, seed=6)
    np.testing.assert_array_equal(lobe["energy"], a["by_depth"])
    np.testing.assert_array_equal(lobe["albedo"], a["total"])
    np.testing.assert_allclose(np.sum(lobe["values"] * lobe["solid_angle"][..., None],
                                      axis=(0, 1)), lobe["albedo"], rtol=1e-12)
    cov = lobe["cov"][1]
    evals, evecs = np.linalg.eigh(cov)
    major = evecs[:, 1]
    angle = np.degrees(np.arctan2(major[1], major[0])) % 180.0
    assert abs(angle - rot) < 2.0, angle
    assert evals[1] > 4 * evals[0]
    assert np.all(np.abs(lobe["mean"][1]) < 5 * lobe["mean_se"][1] + 1e-3)
    assert np.all(lobe["cov_se"][1] > 0) and np.all(lobe["cov_se"][1] < 0.05 * evals[1])
    assert np.all(lobe["values"] >= 0) and lobe["values"].shape == (16, 32, 3)


def test12_scattering_furnace(runtime):
    """An index-matched, non-absorbing scattering slab over a mirror: every scattered
    path comes back out (no TIR can trap it), so the albedo is 1."""
    m = _material({"layers": [{"type": "dielectric", "ior": 1.0, "alpha": 0.2},
                              {"type": "medium", "thickness": 1.0, "sigma_a": 0.0,
                               "sigma_s": 2.0, "g": 0.5}, MIRROR]})
    for theta in (10.0, 60.0):
        a = mc_albedo(m, sph(np.radians(theta), 0.3), samples=50000, seed=int(theta))
        assert np.all(np.abs(a["total"] - 1.0) < 2e-4), a["total"]
        assert np.all(a["by_depth"][0] > 0.2)       # back-scattered before the mirror


def test13_grazing_tir_trapping_converges_with_depth(runtime):
    """At 80° a nearly smooth lossless coat refracts to just inside the critical angle;
    roughness walks paths into TIR where they bounce for long: the truncation loss
    shrinks as max_depth grows (heavy tail, ~1/sqrt(depth))."""
    m = _material({"layers": [{"type": "dielectric", "ior": 1.5, "alpha": 1e-3}, MIRROR]})
    wi = sph(np.radians(80), 0.0)
    loss = [1 - mc_albedo(m, wi, samples=100000, max_depth=d)["total"][0]
            for d in (100, 1000, 10000)]
    assert loss[0] > loss[1] > loss[2] > 0
    assert loss[2] < 2e-3
    assert 2.0 < loss[0] / loss[1] < 4.5 and 2.0 < loss[1] / loss[2] < 4.5   # ≈ √10


@pytest.mark.slow
def test14_pointwise_integrates_to_the_forward_albedo_tightly(runtime):
    """test10 at 0.2 % resolution: a 40 × 80 quadrature of mc_evaluate (2048 samples per
    node) against 2·10⁶ forward walks, on a less rough stack (sharper NEE/MIS lobes)."""
    m = _material({"layers": [
        {"type": "dielectric", "ior": 1.5, "alpha": [0.3, 0.2], "rotation_deg": 20},
        {"type": "medium", "thickness": 0.3, "sigma_a": [0.2, 0.5, 1.0], "sigma_s": 1.0,
         "g": 0.6},
        {"type": "dielectric", "ior": 1.2, "alpha": 0.3},
        {"type": "conductor", "ior": "Au", "alpha": [0.35, 0.25], "rotation_deg": 45}]})
    wi = sph(np.radians(35), 0.4)
    wo, dw = _grid(40, 80)
    f, se = mc_evaluate(m, wi, wo, samples=2048, seed=4)
    w = (wo[..., 2] * dw)[..., None]
    quad = np.sum(f * w, axis=(0, 1))
    quad_se = np.sqrt(np.sum((se * w) ** 2, axis=(0, 1)))
    top = _material({"layers": [m.layers[0].to_dict()]})
    grid_err = np.abs(np.sum(brdfgen.evaluate(top, wi, wo, backend="numpy") * w, axis=(0, 1))
                      - _analytic_albedo(top, wi))
    a = mc_albedo(m, wi, samples=2_000_000, seed=5)
    tol = 4.0 * np.hypot(quad_se, a["total_se"]) + 2 * grid_err
    assert np.all(np.abs(quad - a["total"]) < tol), (quad, a["total"], tol)
    assert np.all(np.abs(quad / a["total"] - 1) < 5e-3)
