"""Lobe roughness from Monte Carlo disc covariances (brdfgen.accuracy.roughness):
the single-lobe estimator is mc_lobe's, and the inversion recovers α of single
interfaces measured by the walk."""

from __future__ import annotations

import numpy as np
import pytest

from brdfgen import Material
from brdfgen.accuracy.roughness import ALPHA_GRID, incident_direction, lobe_roughness, \
    single_lobe_moments, tabulate_disc_variance
from brdfgen.montecarlo import mc_lobe
from brdfgen.reference.fresnel import fresnel_conductor, fresnel_dielectric
from brdfgen.spectral import conductor_preset

pytestmark = pytest.mark.usefixtures("runtime")
SAMPLES = 1 << 17


@pytest.fixture(scope="module")
def table():
    return tabulate_disc_variance([0.0, 30.0, 45.0, 60.0])


def conductor(name, ax, ay, rot=0.0):
    return Material.from_dict({"layers": [{"type": "conductor", "ior": name, "alpha": [ax, ay],
                                           "rotation_deg": rot}]})


def channel_mean_fresnel(name):
    eta, k = (np.array(v) for v in conductor_preset(name))
    return lambda c: np.mean(fresnel_conductor(c[:, None], eta, k), axis=-1)


def test_table_is_monotone_and_narrower_across_the_plane_of_incidence(table):
    assert np.all(np.diff(table.v_par, axis=1)[:, :10] > 0)    # below saturation
    assert np.allclose(table.v_par[0], table.v_perp[0], rtol=1e-6)   # normal incidence
    # oblique light: the lobe is compressed across the plane of incidence (≈ cos θ)
    i60 = 3
    assert np.all(table.v_perp[i60, :8] < table.v_par[i60, :8])
    assert table.alpha.tolist() == ALPHA_GRID.tolist()


@pytest.mark.parametrize("theta,ax,ay,rot", [(0.0, 0.05, 0.05, 0.0), (50.0, 0.3, 0.08, 30.0),
                                             (70.0, 0.02, 0.01, -60.0)])
def test_single_lobe_estimator_is_the_walks(theta, ax, ay, rot):
    """The stratified estimator and mc_lobe's class 0 estimate the same covariance on one
    interface (with the same Fresnel weight): every entry within 4 standard errors."""
    m = conductor("Ag", ax, ay, rot)
    w = incident_direction(theta, 20.0)
    r = mc_lobe(m, w, n_theta=1, n_phi=1, samples=SAMPLES, seed=4)
    e, mean, cov = single_lobe_moments(w, ax, ay, rot, fresnel=channel_mean_fresnel("Ag"))
    z = (r["cov"][0] - cov) / r["cov_se"][0]
    assert np.max(np.abs(z)) < 4.0, z
    assert np.allclose(mean, r["mean"][0], atol=4 * np.max(r["mean_se"][0]) + 1e-4)
    assert e == pytest.approx(r["albedo"].mean(), rel=0.01)


def test_fresnel_weight_matters_for_a_dielectric_at_60_degrees():
    """Why lobe 0 is inverted with its Fresnel weight: at 60° a dielectric's F(θd) shrinks
    the disc variance of an α = 0.05 lobe by a third."""
    w = incident_direction(60.0)
    _, _, c1 = single_lobe_moments(w, 0.05, 0.05)
    _, _, cf = single_lobe_moments(w, 0.05, 0.05, fresnel=lambda c: fresnel_dielectric(c, 1.5))
    assert cf[0, 0] < 0.7 * c1[0, 0]


@pytest.mark.parametrize("name,theta,phi,ax,ay,rot", [
    ("Ag", 0.0, 0.0, 0.15, 0.15, 0.0),
    ("Ag", 60.0, 20.0, 0.15, 0.15, 0.0),
    ("Au", 45.0, 20.0, 0.3, 0.08, 30.0),
    ("Ag", 30.0, 20.0, 0.02, 0.01, -60.0),
    ("Al", 30.0, 20.0, 0.5, 0.2, 80.0),
])
def test_inversion_recovers_alpha_of_single_interfaces(table, name, theta, phi, ax, ay, rot):
    """MC data of one interface → (α_u, α_v, ψ) within 5 % and 3°.  Without the
    anisotropic fixed-point step the isotropic table alone would be ~30 % off for
    (0.3, 0.08)."""
    m = conductor(name, ax, ay, rot)
    w = incident_direction(theta, phi)
    r = mc_lobe(m, w, n_theta=1, n_phi=1, samples=SAMPLES, seed=9)
    lr = lobe_roughness(r["cov"][0], r["cov_se"][0], w, table,
                        fresnel=channel_mean_fresnel(name))
    assert lr.in_range
    assert lr.alpha_u == pytest.approx(max(ax, ay), rel=0.05)
    assert lr.alpha_v == pytest.approx(min(ax, ay), rel=0.05)
    if ax != ay:
        assert lr.anisotropic
        d = (lr.orientation_deg - rot) % 180.0
        assert min(d, 180.0 - d) < 3.0
    else:
        assert not lr.anisotropic


def test_isotropic_table_alone_is_not_enough_for_anisotropic_lobes(table):
    """The reason for the fixed-point step: per-eigenvalue table inversion of an exact
    (0.3, 0.08) covariance misses α_u by more than 20 %."""
    from brdfgen.accuracy.roughness import _table_guess
    w = incident_direction(0.0)
    _, _, cov = single_lobe_moments(w, 0.3, 0.08, 30.0)
    au, av, _, _ = _table_guess(cov, w, table)
    assert abs(au - 0.3) / 0.3 > 0.2
    lr = lobe_roughness(cov, np.zeros((2, 2)), w, table)
    assert lr.alpha_u == pytest.approx(0.3, rel=2e-3)
    assert lr.alpha_v == pytest.approx(0.08, rel=2e-3)
