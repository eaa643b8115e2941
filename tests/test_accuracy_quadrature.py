"""Bin-average quadrature of analytic lobes on mc_lobe's bins (brdfgen.accuracy.quadrature)."""

from __future__ import annotations

import numpy as np
import pytest

from brdfgen import Material, evaluate
from brdfgen.accuracy.quadrature import bin_edges, lobe_quadrature
from brdfgen.accuracy.roughness import incident_direction


def gold(alpha):
    return Material.from_dict({"layers": [{"type": "conductor", "ior": "Au",
                                           "alpha": [alpha, alpha]}]})


@pytest.mark.parametrize("theta", [0.0, 40.0, 80.0])
def test_points_lie_in_their_bins_and_weights_sum_to_one(theta):
    q = lobe_quadrature(incident_direction(theta, 30.0), 0.01, 8, 16)
    assert np.allclose(np.linalg.norm(q.directions, axis=1), 1.0)
    n = q.n_theta * q.n_phi
    assert np.allclose(np.bincount(q.bin, q.weight, minlength=n), 1.0)
    th = np.arccos(np.clip(q.directions[:, 2], -1, 1))
    ph = np.mod(np.arctan2(q.directions[:, 1], q.directions[:, 0]), 2 * np.pi)
    i, j = q.bin // q.n_phi, q.bin % q.n_phi
    assert np.all((th >= q.theta_edges[i] - 1e-12) & (th <= q.theta_edges[i + 1] + 1e-12))
    assert np.all((ph >= q.phi_edges[j] - 1e-12) & (ph <= q.phi_edges[j + 1] + 1e-12))
    # the solid angles are mc_lobe's
    assert np.allclose(q.solid_angle, bin_edges(8, 16)[2])
    assert q.solid_angle.sum() == pytest.approx(2 * np.pi)


def test_cosine_integrates_exactly():
    """∫ cos θ / π dω = 1: the sub-cells are evaluated at their cos θ midpoints with exact
    solid angles, so any function linear in cos θ integrates exactly."""
    q = lobe_quadrature(incident_direction(30.0), 0.05)
    g = q.directions[:, 2:3] / np.pi
    assert q.integral(g)[0] == pytest.approx(1.0, abs=1e-12)


def test_peak_is_refined_only_near_the_specular_direction():
    w = incident_direction(30.0)
    sharp, broad = lobe_quadrature(w, 0.01), lobe_quadrature(w, 0.5)
    assert broad.size == 32 * 64 * 4          # 2 × 2 sub-cells everywhere
    assert broad.size < sharp.size < 2 * broad.size


@pytest.mark.parametrize("alpha,theta", [(0.01, 0.0), (0.01, 30.0), (0.01, 80.0),
                                         (0.1, 0.0), (0.3, 60.0)])
def test_narrow_lobes_integrate_to_half_a_percent(alpha, theta):
    """The default density against a 3× denser one: albedo within 0.5 %, bins within 1 %
    (rRMSE) -- far below the reference noise of the benchmark (≥ 1 %)."""
    m, w = gold(alpha), incident_direction(theta)
    vals = []
    for refine in (1.0, 3.0):
        q = lobe_quadrature(w, alpha, refine=refine)
        g = evaluate(m, q.directions, w, backend="numpy") * q.directions[:, 2:3]
        vals.append((q.bin_average(g), q.solid_angle))
    (a, om), (b, _) = vals
    alb_a, alb_b = (np.sum(x * om[..., None], axis=(0, 1)) for x in (a, b))
    assert np.allclose(alb_a, alb_b, rtol=5e-3)
    rr = np.sqrt(np.sum(om[..., None] * (a - b) ** 2) / np.sum(om[..., None] * b ** 2))
    assert rr < 0.01


def test_normal_incidence_albedo_against_a_one_dimensional_integral():
    """At normal incidence an isotropic lobe is a function of θ alone: a 400k-point
    midpoint rule in θ is the reference for the 2-D bin quadrature."""
    m, w = gold(0.01), incident_direction(0.0)
    q = lobe_quadrature(w, 0.01)
    g = evaluate(m, q.directions, w, backend="numpy") * q.directions[:, 2:3]
    edges = np.linspace(0.0, 0.5 * np.pi, 400_001)
    th = 0.5 * (edges[1:] + edges[:-1])
    x = np.stack([np.sin(th), np.zeros_like(th), np.cos(th)], -1)
    f = evaluate(m, x, w, backend="numpy")
    ref = np.sum(2 * np.pi * f * (np.cos(th) * np.sin(th) * np.diff(edges))[:, None], axis=0)
    assert np.allclose(q.integral(g), ref, rtol=5e-3)


@pytest.mark.parametrize("alpha,rotation,theta", [((0.2, 0.01), 0.0, 80.0),
                                                  ((0.5, 0.01), 0.0, 80.0),
                                                  ((0.2, 0.01), 30.0, 65.0)])
def test_anisotropic_stripes_integrate_with_a_lobe_component(alpha, rotation, theta):
    """A sharp anisotropic lobe reflects into a stripe the (θ, φ) grid cannot resolve away
    from the peak (its albedo came out 35-39 % low); with the lobe as a component the
    albedo matches the visible-normal integral (a 600² lattice) within 0.2 %, and the bins
    a 3× denser lattice with a 4× denser grid within 3 % (rRMSE)."""
    from brdfgen.accuracy.roughness import single_lobe_moments
    from brdfgen.reference.fresnel import fresnel_dielectric
    m = Material.from_dict({"layers": [{"type": "dielectric", "ior": 1.5, "alpha": list(alpha),
                                        "rotation_deg": rotation}]})
    w = incident_direction(theta)
    exact, _, _ = single_lobe_moments(w, *alpha, rotation, grid=600,
                                      fresnel=lambda c: fresnel_dielectric(c, 1.5))
    comp = [(alpha[0], alpha[1], np.radians(rotation))]
    vals = []
    for refine, grid in ((1.0, 128), (4.0, 384)):
        q = lobe_quadrature(w, min(alpha), refine=refine, lobes=comp, lobe_grid=grid)
        g = evaluate(m, q.directions, w, backend="numpy") * q.directions[:, 2:3]
        vals.append((q.bin_average(g), q.integral(g)[0], q.solid_angle))
    (a, alb, om), (b, _, _) = vals
    assert alb == pytest.approx(exact, rel=2e-3)
    om = om[..., None]
    assert np.sqrt(np.sum(om * (a - b) ** 2) / np.sum(om * b ** 2)) < 0.03
    plain = lobe_quadrature(w, min(alpha))
    g = evaluate(m, plain.directions, w, backend="numpy") * plain.directions[:, 2:3]
    assert abs(plain.integral(g)[0] / exact - 1.0) > 0.02   # why the component is needed


def test_lobe_components_only_for_sharp_anisotropic_lobes():
    from brdfgen.accuracy.quadrature import needs_lobe_component
    assert needs_lobe_component(0.2, 0.01) and needs_lobe_component(0.01, 0.05)
    assert not needs_lobe_component(0.01, 0.01) and not needs_lobe_component(0.3, 0.15)
