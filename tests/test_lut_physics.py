"""Limits and bounds the LUT integrals must obey (issue 3, "physics")."""

import numpy as np
import pytest

from brdfgen.lut import bake_lut, evaluate_spec, resolve
from brdfgen.reference.fresnel import fresnel_conductor, fresnel_dielectric


def _eval(name, **coords):
    return evaluate_spec(resolve(name), **coords)


def test01_albedo_tends_to_one_for_smooth_surfaces(runtime):
    """E(μ, α → 0) with F = 1 tends to 1, monotonically, and is 1 at α = 0."""
    mu = np.array([0.1, 0.3, 0.6, 1.0])
    gaps = [1.0 - _eval("kulla_conty", alpha=a, cos_theta=mu)[..., 0]
            for a in (1e-1, 1e-2, 1e-3, 1e-4)]
    for coarse, fine in zip(gaps[:-1], gaps[1:]):
        assert np.all(fine <= coarse + 1e-12)
    assert np.all(gaps[-1] < 2e-4) and np.all(gaps[-1] >= -1e-12)
    np.testing.assert_array_equal(_eval("kulla_conty", alpha=0.0, cos_theta=mu)[..., 0], 1.0)


def test02_fgd_is_bounded_by_the_albedo(runtime):
    """0 <= FGD <= E(μ, α) <= 1 on a whole (small) FGD table: F <= 1 pointwise."""
    ds = bake_lut("fgd", resolution=(12, 10, 12, 8), dtype="float64")
    fgd = ds.data[..., 0]
    assert np.all(fgd >= 0.0) and np.all(fgd <= 1.0)
    mu, alpha = ds.axes[0].values, ds.axes[1].values
    e = _eval("kulla_conty", alpha=alpha[None, :], cos_theta=mu[:, None])[..., 0]
    assert np.all(fgd <= e[:, :, None, None] + 1e-7)


def test03_conductor_with_huge_kappa_is_the_f1_albedo(runtime):
    """FGD(κ → ∞) → E: 1 − F ≈ 4η/κ² at normal incidence, so the gap falls like 1/κ²."""
    mu, alpha = np.array([[0.2], [0.7]]), np.array([0.05, 0.3, 0.8])
    e = _eval("kulla_conty", alpha=alpha, cos_theta=mu)[..., 0]
    gaps = []
    for kappa in (10.0, 100.0, 1000.0):
        f = _eval("fgd", cos_theta=mu, alpha=alpha, eta=1.0, kappa=kappa)[..., 0]
        gaps.append(np.max(e - f))
        assert np.all(f <= e + 1e-7)
    assert gaps[1] < 0.02 * gaps[0] and gaps[2] < 0.02 * gaps[1] and gaps[2] < 1e-5


def test04_smooth_limits_are_exact(runtime):
    """α = 0: FGD = F(μ), dielectric E = F + (1 − F) = 1, DFG = (1 − Fc(μ), Fc(μ))."""
    mu = np.linspace(0.0, 1.0, 11)
    f = _eval("fgd", cos_theta=mu, alpha=0.0, eta=0.2, kappa=3.0)[..., 0]
    np.testing.assert_allclose(f, fresnel_conductor(mu, 0.2, 3.0), atol=1e-15)
    f = _eval("fgd", cos_theta=mu, alpha=0.0, eta=1.5, kappa=0.0)[..., 0]
    np.testing.assert_allclose(f, fresnel_dielectric(mu, 1.5), atol=1e-15)
    e = _eval("kulla_conty_dielectric", eta=np.array([1.2, 2.5]), alpha=0.0, cos_theta=mu[:, None])
    np.testing.assert_allclose(e, 1.0, atol=1e-15)
    d = _eval("dfg", alpha=0.0, cos_theta=mu)
    np.testing.assert_allclose(d[..., 1], (1 - mu) ** 5, atol=1e-15)
    np.testing.assert_allclose(d.sum(-1), 1.0, atol=1e-15)


def test05_dfg_scale_plus_bias_at_normal_incidence(runtime):
    """scale + bias at NoV = 1, α → 0 tends to 1, and bias to Fc(1) = 0 (like α²: the
    microfacets seen at normal incidence tilt by ~α, VoH = cos(tilt))."""
    d = [_eval("dfg", alpha=a, cos_theta=1.0) for a in (0.1, 0.01, 1e-3)]
    sums = [v.sum() for v in d]
    assert sums[0] < sums[1] < sums[2] <= 1.0 + 1e-12 and 1.0 - sums[2] < 1e-5
    assert d[0][1] > 50 * d[1][1] > 50 * 50 * d[2][1] > 0.0


@pytest.mark.parametrize("name,avg,extra", [
    ("kulla_conty", "kulla_conty_avg", {}),
    ("kulla_conty_dielectric", "kulla_conty_dielectric_avg", {"side": "exit"}),
])
def test06_e_avg_is_the_moment_of_its_own_e_table(runtime, name, avg, extra):
    """E_avg(α[, η]) = 2 ∫ E μ dμ of its own E table: the E table baked with nodes in
    t = sqrt μ and integrated as 4 ∫ E t³ dt (Simpson) at the same α (and η)."""
    n_t = 129
    common = dict(sampling="nodes", dtype="float64", **extra)
    if name == "kulla_conty":
        e = bake_lut(name, resolution=(5, n_t), nov="sqrt", **common)
        a = bake_lut(avg, resolution=(5,), **common)
    else:
        e = bake_lut(name, resolution=(3, 4, n_t), nov="sqrt", **common)
        a = bake_lut(avg, resolution=(3, 4), **common)
    for ea, aa in zip(e.axes[:-1], a.axes):
        np.testing.assert_array_equal(ea.values, aa.values)
    t = np.linspace(0.0, 1.0, n_t)
    np.testing.assert_allclose(e.axes[-1].values, t * t, atol=1e-15)
    wts = np.ones(n_t)
    wts[1:-1:2], wts[2:-1:2] = 4.0, 2.0
    simpson = 4.0 * np.sum(e.data[..., 0] * (t ** 3 * wts) * (t[1] - t[0]) / 3.0, axis=-1)
    np.testing.assert_allclose(simpson, a.data[..., 0], rtol=0, atol=5e-5)


def test07_tir_is_one_above_one_and_a_share(runtime):
    """τ ∈ [0, 1]; τ = 1 exactly for η >= 1; τ grows with η (a wider escape cone); with an
    almost closed cone (η → 0: half-angle asin η) only ~π η² × O(1) escapes -- which also
    checks that the rule integrates the visible-normal density to 1."""
    ds = bake_lut("tir", resolution=(9, 7, 6), dtype="float64")
    tau = ds.data[..., 0]
    assert np.all((tau >= 0.0) & (tau <= 1.0))
    np.testing.assert_array_equal(tau[:, :, -1], 1.0)            # the η = 1 nodes
    assert np.all(np.diff(tau, axis=2) >= -1e-9)
    mu, alpha = np.array([[0.2], [0.9]]), np.array([0.05, 0.4, 1.0])
    np.testing.assert_array_equal(_eval("tir", cos_theta=mu, alpha=alpha, eta=1.3), 1.0)
    closed = _eval("tir", cos_theta=mu, alpha=alpha, eta=1e-3)
    assert np.all(np.abs(closed) < 1e-5)


def test08_dielectric_albedo_is_bounded(runtime):
    """0 <= R + T <= 1 for entering and exiting light; the reflected part is FGD's."""
    for side in ("enter", "exit"):
        ds = bake_lut("kulla_conty_dielectric", resolution=(4, 6, 9), side=side, dtype="float64")
        assert np.all(ds.data >= 0.0) and np.all(ds.data <= 1.0 + 1e-9)
    from brdfgen.lut.bake import run_cells
    from brdfgen.reference.lut_quadrature import LUT_KIND_DIELECTRIC
    r, _ = run_cells(LUT_KIND_DIELECTRIC, [0.4, 0.8], [0.2, 0.6], [0.8, 1.7], [0.0, 0.0], 12)
    fgd = _eval("fgd", cos_theta=np.array([0.4, 0.8]), alpha=np.array([0.2, 0.6]),
                eta=np.array([0.8, 1.7]), kappa=0.0)[..., 0]
    np.testing.assert_allclose(r, fgd, atol=1e-7)
