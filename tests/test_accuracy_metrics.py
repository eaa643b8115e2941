"""Error metrics of the accuracy benchmark (brdfgen.accuracy.metrics)."""

from __future__ import annotations

import numpy as np
import pytest

from brdfgen.accuracy.metrics import MIN_LOBE_FRACTION, lobe_energy_errors, lobe_rrmse, \
    orientation_error_deg, relative_l1, roughness_error
from brdfgen.accuracy.quadrature import bin_edges


def test_relative_l1_values():
    assert relative_l1([1.0, 2.0, 3.0], [1.0, 2.0, 3.0]) == 0.0
    assert relative_l1([1.1, 2.0, 2.7], [1.0, 2.0, 3.0]) == pytest.approx(0.4 / 6.0)
    assert np.isnan(relative_l1([1.0], [0.0]))


def test_lobe_energy_errors_skip_negligible_lobes():
    ref = np.array([[0.04, 0.04, 0.04], [0.5, 0.3, 0.1], [1e-4, 1e-4, 1e-4]])
    got = ref * np.array([[1.0], [1.2], [3.0]])
    per, agg = lobe_energy_errors(got, ref)
    assert per[0] == 0.0
    assert per[1] == pytest.approx(0.2)
    assert np.isnan(per[2])                      # below MIN_LOBE_FRACTION of the total
    assert agg == pytest.approx((0.2 * 0.9 + 2.0 * 3e-4) / (0.12 + 0.9 + 3e-4))
    assert MIN_LOBE_FRACTION < 0.05


def test_rrmse_is_zero_for_the_reference_itself_and_scales_with_the_error():
    rng = np.random.default_rng(0)
    _, _, omega = bin_edges(8, 16)
    m = rng.uniform(0.1, 2.0, (8, 16, 3))
    se = 0.01 * m
    r0 = lobe_rrmse(m, m, se, omega)
    assert r0["rrmse"] == 0.0 and r0["corrected"] == 0.0
    r = lobe_rrmse(1.05 * m, m, se, omega)
    assert r["rrmse"] == pytest.approx(0.05)
    assert r["floor"] == pytest.approx(0.01)
    assert r["corrected"] == pytest.approx(np.sqrt(0.05 ** 2 - 0.01 ** 2))


def test_rrmse_correction_removes_reference_noise():
    """An exact model against a noisy reference: raw rRMSE ≈ floor, corrected ≈ 0."""
    rng = np.random.default_rng(1)
    _, _, omega = bin_edges(32, 64)
    truth = rng.uniform(0.5, 1.5, (32, 64, 3))
    se = 0.05 * truth
    noisy = truth + se * rng.normal(size=truth.shape)
    r = lobe_rrmse(truth, noisy, se, omega)
    assert r["rrmse"] == pytest.approx(r["floor"], rel=0.05)
    assert r["corrected"] < 0.3 * r["floor"]


def test_orientation_and_roughness_errors():
    assert orientation_error_deg(10.0, 170.0) == pytest.approx(20.0)
    assert orientation_error_deg(0.0, 90.0) == pytest.approx(90.0)
    assert orientation_error_deg(-89.0, 89.0) == pytest.approx(2.0)
    assert orientation_error_deg(45.0, 225.0) == pytest.approx(0.0)
    assert roughness_error(0.11, 0.1) == pytest.approx(0.1)
