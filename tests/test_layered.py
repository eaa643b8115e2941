"""The analytic layered model: kernel vs twin, limits, symmetries, energy, stability."""

import itertools

import numpy as np
import pytest

import brdfgen
from brdfgen.conventions import spherical_to_direction
from brdfgen.material import Material
from brdfgen.options import PAPER_DEFAULTS as PAPER, ModelOptions
from brdfgen.reference import layered as L
from brdfgen.lut import model_luts
from brdfgen.reference.covariance import roughness_to_variance
from brdfgen.statistical_cap import material_statistical_cap
from conftest import random_directions
from layered_stacks import random_stack

COATED_GOLD = {"layers": [
    {"type": "dielectric", "ior": 1.5, "alpha": 0.1},
    {"type": "medium", "thickness": 0.5, "sigma_a": [0.2, 0.5, 1.0]},
    {"type": "conductor", "ior": [0.18, 0.42, 1.37], "k": [3.42, 2.35, 1.77], "alpha": 0.3},
]}

#: the view-driven model of Yamaguchi / HDRP with exact Fresnel energies (not the default)
VIEW = ModelOptions(lobes="statistical", energy="fresnel", s_mode="normal", cosine="view")
FRESNEL_OPTIONS = [ModelOptions(lobes="statistical", energy="fresnel", s_mode=s, cosine=c,
                                exact_top=e)
                   for s, c, e in itertools.product(("normal", "angular"), ("view", "half"),
                                                    (True, False))]
ALL_OPTIONS = [ModelOptions(lobes="statistical", energy=en, s_mode=s, cosine=c, exact_top=e)
               for en, s, c, e in itertools.product(("fresnel", "fgd", "fgd_tir"),
                                                    ("normal", "angular"), ("view", "half"),
                                                    (True, False))]


def _oid(o):
    return f"{o.energy}-{o.s_mode}-{o.cosine}-{int(o.exact_top)}"


def test01_self_consistency_vector():
    """docs/model.md §1.10: lobes of coat | absorbing medium | conductor, exact Fresnel."""
    m = Material.from_dict(COATED_GOLD)
    e, cov = L.layered_lobes(m.pack(), np.array([1.0, 0.5]), 0)
    np.testing.assert_allclose(e[0, 0], 0.04, atol=1e-12)
    np.testing.assert_allclose(e[1, 0], 0.08919, atol=1e-5)
    # one lobe per interface (the medium emits none): index 1 is the base
    assert e.shape == (2, 2, 3)
    np.testing.assert_allclose(e[0, 1], [0.72025, 0.41330, 0.09431], atol=1e-5)
    np.testing.assert_allclose(e[1, 1], [0.64230, 0.34031, 0.07073], atol=1e-5)
    np.testing.assert_allclose(cov[:, 1, 0], [0.589847, 0.974040], atol=1e-6)
    au, av, _, _ = L.lobe_to_ggx(cov)
    np.testing.assert_allclose(au[:, 1], [0.40600, 0.52615], atol=1e-5)
    np.testing.assert_allclose(au[:, 0], 0.1, rtol=1e-12)


@pytest.mark.parametrize("options", ALL_OPTIONS, ids=_oid)
def test02_kernel_matches_twin(options, precision):
    """≥ 10⁴ random stacks × directions per precision and option set (every energy
    back-end, s mode, recursion cosine and top-lobe choice).  Each new stack costs its
    energy cap table (brdfgen/statistical_cap.py, 0.2–3 s): 10 stacks (5 with the LUT
    back-ends) of 10⁴ / n pairs, not 50 (25) of 200 (400)."""
    rng = np.random.default_rng(2 * options.bits() + (precision == "float64"))
    n_stacks = 10 if options.energy == "fresnel" else 5   # 5 × 2000 pairs = 10⁴
    worst = 0.0
    for _ in range(n_stacks):
        m = random_stack(rng)
        n_pairs = 10_000 // n_stacks
        wi, wo = random_directions(rng, n_pairs), random_directions(rng, n_pairs)
        dt = np.dtype(precision)
        wi, wo = (w.astype(dt).astype(np.float64) for w in (wi, wo))
        wi /= np.linalg.norm(wi, axis=1)[:, None]
        wo /= np.linalg.norm(wo, axis=1)[:, None]
        ref = brdfgen.evaluate(m, wi, wo, backend="numpy", options=options)
        got = brdfgen.evaluate(m, wi, wo, precision=precision, options=options)
        assert np.all(np.isfinite(got)) and np.all(got >= 0)
        scale = np.maximum(np.abs(ref), 1e-2)
        worst = max(worst, float(np.max(np.abs(got - ref) / scale)))
    # float32: pairs nearly opposite and grazing make h = normalize(wi + wo), hence the
    # half-vector cosine, ill-conditioned (measured worst 3.4e-2 over 2·10⁵ pairs)
    assert worst < (5e-2 if precision == "float32" else 1e-8), worst


def test03_single_interface_is_the_microfacet_brdf(rng):
    from brdfgen.reference.microfacet_interface import interface_reflection_rgb
    d = {"layers": [{"type": "conductor", "ior": "Au", "alpha": [0.3, 0.05], "rotation_deg": 20}]}
    m = Material.from_dict(d)
    wi, wo = random_directions(rng, 5000), random_directions(rng, 5000)
    p = m.pack()[0]
    want = interface_reflection_rgb(wi, wo, p[7], p[8], p[9], p[10], p[1:4], p[4:7])
    got = L.layered_brdf(wi, wo, m.pack(), 1, None, None, VIEW.bits())
    np.testing.assert_array_equal(got, want)
    np.testing.assert_allclose(brdfgen.evaluate(m, wi, wo), want, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("options", FRESNEL_OPTIONS[:4], ids=lambda o: f"{o.s_mode}-{o.cosine}")
def test04_index_matched_coat_vanishes(options, rng):
    """A coat of IOR 1 (no medium) leaves the base unchanged: evaluate removes it
    (brdfgen.model.optical_stack), and the recursion itself, given the coat, gives it no
    energy and draws the base as its statistical lobe."""
    base = {"type": "conductor", "ior": "Cu", "alpha": [0.25, 0.08], "rotation_deg": 33}
    coated = Material.from_dict({"layers": [
        {"type": "dielectric", "ior": 1.0, "alpha": [0.2, 0.05], "rotation_deg": -10}, base]})
    alone = Material.from_dict({"layers": [base]})
    stat = ModelOptions(lobes="statistical", energy=options.energy, s_mode=options.s_mode,
                        cosine=options.cosine,
                        exact_top=False)
    wi, wo = random_directions(rng, 3000), random_directions(rng, 3000)
    a = brdfgen.evaluate(coated, wi, wo, backend="numpy", options=options)
    b = brdfgen.evaluate(alone, wi, wo, backend="numpy", options=options)
    np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-14)
    dummy = np.zeros(1)
    # both capped by the base's table (the coat's top lobe reflects nothing: A_top = 0)
    a = L.layered_brdf(wi, wo, coated.pack(), 2, dummy, dummy, options.bits(),
                       material_statistical_cap(alone, stat))
    b = brdfgen.evaluate(alone, wi, wo, backend="numpy", options=stat)
    np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-14)
    w = spherical_to_direction(0.7, 2.0)
    lc = brdfgen.lobes(coated, w, options=options)
    la = brdfgen.lobes(alone, w, options=options)
    assert np.all(lc[0].energy == 0)
    np.testing.assert_allclose(lc[1].energy, la[0].energy, rtol=1e-12)
    assert lc[1].alpha_u == pytest.approx(0.25) and lc[1].alpha_v == pytest.approx(0.08)
    assert lc[1].orientation_deg == pytest.approx(33.0)


def _rot(w, a):
    return np.stack([np.cos(a) * w[:, 0] - np.sin(a) * w[:, 1],
                     np.sin(a) * w[:, 0] + np.cos(a) * w[:, 1], w[:, 2]], -1)


@pytest.mark.parametrize("options", FRESNEL_OPTIONS, ids=lambda o: f"{o.s_mode}-{o.cosine}-{int(o.exact_top)}")
def test06_rotating_every_layer_rotates_the_brdf(options, rng):
    m = random_stack(rng, 4)
    delta = 41.0
    d = m.to_dict()
    for layer in d["layers"]:
        if layer["type"] != "medium":
            layer["rotation_deg"] += delta
    m2 = Material.from_dict(d)
    wi, wo = random_directions(rng, 2000), random_directions(rng, 2000)
    a = brdfgen.evaluate(m2, wi, wo, backend="numpy", options=options)
    b = brdfgen.evaluate(m, _rot(wi, -np.radians(delta)), _rot(wo, -np.radians(delta)),
                         backend="numpy", options=options)
    np.testing.assert_allclose(a, b, rtol=1e-8, atol=1e-12)


def test07_isotropic_layers_ignore_phi_h(rng):
    d = {"layers": [{"type": "dielectric", "ior": 1.4, "alpha": 0.15, "rotation_deg": 70},
                    {"type": "medium", "thickness": 0.3, "sigma_a": [0.5, 0.1, 0.0]},
                    {"type": "conductor", "ior": "Ag", "alpha": 0.35, "rotation_deg": -20}]}
    m = Material.from_dict(d)
    assert m.is_isotropic
    wi, wo = random_directions(rng, 2000), random_directions(rng, 2000)
    for opts in FRESNEL_OPTIONS:
        a = brdfgen.evaluate(m, wi, wo, backend="numpy", options=opts)
        b = brdfgen.evaluate(m, _rot(wi, 1.234), _rot(wo, 1.234), backend="numpy", options=opts)
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)


def test08_equal_rotations_keep_covariance_diagonal_per_axis_scheme():
    """All layers in one frame: Σ stays diagonal there, and its diagonal equals two scalar
    recursions run per axis (Weier & Belcour 2020's scheme as a special case)."""
    rng = np.random.default_rng(8)
    for _ in range(20):
        m = random_stack(rng, 4)
        d = m.to_dict()
        phi = float(rng.uniform(-90, 90))
        for layer in d["layers"]:
            if layer["type"] != "medium":
                layer["rotation_deg"] = phi
        m = Material.from_dict(d)
        mu = rng.uniform(0.05, 1.0, 16)
        e, cov = L.layered_lobes(m.pack(), mu, 0)
        # rotate Σ back into the common layer frame: b' must vanish
        c, s = np.cos(np.radians(phi)), np.sin(np.radians(phi))
        a_, b_, c_ = cov[..., 0], cov[..., 1], cov[..., 2]
        xx = c * c * a_ + 2 * c * s * b_ + s * s * c_
        xy = -c * s * a_ + (c * c - s * s) * b_ + c * s * c_
        yy = s * s * a_ - 2 * c * s * b_ + c * c * c_
        np.testing.assert_allclose(xy, 0.0, atol=1e-12 * max(1.0, np.abs(cov).max()))
        per_axis = []
        for axis in ("x", "y"):
            dd = m.to_dict()
            for layer in dd["layers"]:
                if layer["type"] != "medium":
                    ax, ay = layer["alpha"]
                    v = ax if axis == "x" else ay
                    layer["alpha"], layer["rotation_deg"] = [v, v], 0.0
            _, cv1 = L.layered_lobes(Material.from_dict(dd).pack(), mu, 0)
            per_axis.append(cv1[..., 0])
        np.testing.assert_allclose(xx, per_axis[0], rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(yy, per_axis[1], rtol=1e-10, atol=1e-14)


def test09_energy_conservation_of_the_lobes():
    """Σ_k e_k ≤ 1 (lossless: ≈ 1 when the base reflects everything) for thousands of
    random stacks and cosines."""
    rng = np.random.default_rng(9)
    mu = np.concatenate([np.geomspace(1e-4, 1, 24), rng.uniform(0, 1, 8)])
    for i in range(2000):
        lossless = i % 2 == 0
        m = random_stack(rng, 4, lossless=lossless, extreme=i % 3 == 0)
        e, _ = L.layered_lobes(m.pack(), mu, VIEW.bits())
        total = e.sum(axis=1)
        assert np.all(total <= 1 + 1e-9), (m.to_dict(), total.max())
        assert np.all(e >= 0)
        if i % 10 == 0:   # the LUT back-ends (FGD ≤ 1, TIR ∈ [0, 1]) conserve energy too
            for en in ("fgd", "fgd_tir"):
                opts = ModelOptions(lobes="statistical", s_mode="angular", energy=en)
                luts = model_luts(opts)
                e, _ = L.layered_lobes(m.pack(), mu, opts.bits(), luts.get("fgd"), luts.get("tir"))
                assert np.all(e.sum(axis=1) <= 1 + 1e-6) and np.all(e >= 0), en


def _albedo_over_wi(m, wo, options, n=128):
    """∫ f(wi, wo) cos θi dωi by a midpoint rule on (cos θi, φi), on the device."""
    ct = (np.arange(n) + 0.5) / n
    ph = (np.arange(n) + 0.5) / n * 2 * np.pi
    C, P = np.meshgrid(ct, ph, indexing="ij")
    s = np.sqrt(1 - C * C)
    wi = np.stack([s * np.cos(P), s * np.sin(P), C], -1).reshape(-1, 3)
    f = brdfgen.evaluate(m, wi, np.broadcast_to(wo, wi.shape), precision="float32",
                         options=options)
    return (f * wi[:, 2:3]).sum(axis=0) * (1 / n) * (2 * np.pi / n)


@pytest.mark.parametrize("options", [VIEW, ModelOptions(lobes="statistical", s_mode="angular",
                                                       energy="fresnel", exact_top=False,
                                                       cosine="view"),
                                     ModelOptions(lobes="statistical", energy="fresnel",
                                                  s_mode="angular",
                                                  cosine="view"),
                                     ModelOptions()],
                         ids=["view", "statistical-top", "angular-s", "default"])
def test10_albedo_at_most_one(runtime, options):
    """∫ f cos θi dωi ≤ 1 by quadrature for random lossless and lossy stacks and view
    angles up to 89°.  View-driven model: the lobes are fixed by wo, each lobe's D G2
    integrates to ≤ 1 and Σ e_k ≤ 1.  The default (half-vector, FGD, exact top) is not
    bounded by construction (test10b) but meets the same bound on these draws (measured
    worst 0.983, as for the view-driven model).  α ≥ 0.15 so that the 128² midpoint rule
    resolves every lobe."""
    rng = np.random.default_rng(10)
    worst = 0.0
    for i in range(40):
        m = random_stack(rng, 3, lossless=i % 2 == 0, min_alpha=0.15)
        for theta in (0.0, 60.0, 89.0):
            wo = spherical_to_direction(np.radians(theta), rng.uniform(0, 2 * np.pi))
            worst = max(worst, float(_albedo_over_wi(m, wo, options).max()))
    assert 0.5 < worst <= 1.0 + 5e-3, worst   # lossless stacks come close to 1


def test10b_half_vector_variant_energy_is_bounded_not_conserved(runtime):
    """The reciprocal variant re-runs the recursion per pair with μ0 = |wi·h|, so its
    albedo is not bounded by Σ e_k: at grazing view it exceeded 1 by a few percent
    (measured 1.049 for lossless stacks, α ≥ 0.2, θo = 89°) until the statistical lobes'
    energy cap (kernels/statistical_cap.h); now it stays at most 1 + 1e-3 there."""
    rng = np.random.default_rng(1)
    opts = ModelOptions(lobes="statistical", energy="fresnel", s_mode="normal", cosine="half",
                        exact_top=False)
    worst = 0.0
    for _ in range(8):
        m = random_stack(rng, 3, lossless=True, min_alpha=0.2)
        for theta in (0.0, 89.0):
            wo = spherical_to_direction(np.radians(theta), 0.3)
            worst = max(worst, float(_albedo_over_wi(m, wo, opts).max()))
    assert worst <= 1.0 + 1e-3, worst


def test11_half_vector_variant_is_reciprocal(rng):
    opts = ModelOptions(lobes="statistical", energy="fresnel", s_mode="normal", cosine="half",
                        exact_top=False)
    for _ in range(10):
        m = random_stack(rng, 4)
        wi, wo = random_directions(rng, 1000), random_directions(rng, 1000)
        a = brdfgen.evaluate(m, wi, wo, backend="numpy", options=opts)
        b = brdfgen.evaluate(m, wo, wi, backend="numpy", options=opts)
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)
    assert opts.reciprocal and ModelOptions().reciprocal and not VIEW.reciprocal


@pytest.mark.parametrize("options", ALL_OPTIONS, ids=_oid)
def test12_stability_extreme_parameters(options, precision):
    """θ to 90°, α from 1e-4, IOR ratios 1.0001…4 and below 1 (TIR), κ to 10, thick media:
    finite and non-negative."""
    rng = np.random.default_rng(12 + options.bits())
    # every new statistical stack builds its energy-cap table (0.2-3 s for these 4-layer
    # extreme stacks), so the statistical sets draw fewer stacks here; the slow stress
    # draw (tests/test_stress.py test02) covers many more
    n = 40 if options.energy == "fresnel" else 15
    for _ in range(n if options.lobes == "refracted" else max(3, n // 5)):
        m = random_stack(rng, 4, extreme=True)
        wi = random_directions(rng, 250, grazing_fraction=0.4)
        wo = random_directions(rng, 250, grazing_fraction=0.4)
        f = brdfgen.evaluate(m, wi, wo, precision=precision, options=options)
        assert np.all(np.isfinite(f)) and np.all(f >= 0), m.to_dict()


def test13_lobes_api():
    m = Material.from_dict(COATED_GOLD)
    lob = brdfgen.lobes(m, [0.0, 0.0, 1.0], options=VIEW)   # exact Fresnel energies
    assert [x.interface for x in lob] == [0, 1]
    assert lob[0].alpha_u == pytest.approx(0.1) and lob[0].energy == pytest.approx([0.04] * 3)
    assert lob[1].alpha_u == pytest.approx(0.40600, abs=1e-5)
    with pytest.raises(brdfgen.InputError, match="w: must point above"):
        brdfgen.lobes(m, [0.0, 0.0, -1.0])
    # an anisotropic, rotated base gives an oriented lobe along its own tangent
    d = {"layers": [{"type": "dielectric", "ior": 1.5, "alpha": 0.01},
                    {"type": "conductor", "ior": "Au", "alpha": [0.4, 0.05], "rotation_deg": 60}]}
    lb = brdfgen.lobes(d, [0.0, 0.0, 1.0], options=PAPER)[1]
    assert lb.orientation_deg == pytest.approx(60.0, abs=1e-6) and lb.alpha_u > lb.alpha_v
    assert lb.alpha_u > 0.4   # leaving the denser coat spreads the base lobe (J0i = η)
    assert roughness_to_variance(lb.alpha_u) == pytest.approx(lb.covariance[0] + lb.covariance[2]
                                                              - roughness_to_variance(lb.alpha_v))
    assert lb.ior == 1.0
    # the refracted lobes (default) live in the coat: in h-space there the base's own
    # roughness (the smooth coat adds almost no spread) on its own axis; reported as it
    # leaves (docs/accuracy.md), along the same axis and wider: the disc scales by 1.5 on
    # the way out, which a rough axis shows less than a smooth one (the disc is bounded)
    top, base = brdfgen.lobes(d, [0.0, 0.0, 1.0])
    au, av, c, s = L.lobe_to_ggx(base.covariance)
    assert base.ior == 1.5 and np.degrees(np.arctan2(s, c)) == pytest.approx(60.0, abs=1e-6)
    assert au == pytest.approx(0.4, rel=2e-2) and av == pytest.approx(0.05, rel=0.1)
    assert base.orientation_deg == pytest.approx(60.0, abs=0.5)
    assert 1.1 * au < base.alpha_u < 1.5 * au and 1.4 * av < base.alpha_v < 1.8 * av
    assert top.energy == pytest.approx([0.04] * 3, rel=1e-3)
    assert 0.5 < base.energy[0] < 0.96 - 0.04 and base.energy[2] < base.energy[0]
