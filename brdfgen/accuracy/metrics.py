"""Error metrics of the analytic model against the Monte Carlo reference (issue 6).

All are relative and dimensionless (0.05 = 5 %):

- :func:`relative_l1` -- albedo errors: Σ_c |a_c − m_c| / Σ_c m_c over the RGB channels
  (a colour-weighted relative error: gold's weak blue channel does not dominate);
- :func:`lobe_energy_errors` -- per lobe k, the model's lobe energy e_k against the MC
  albedo of depth class k (paths whose deepest interface is k), plus their aggregate
  Σ_k Σ_c |Δ| / Σ_k Σ_c m (the fraction of the reflected energy put in the wrong lobe or
  missing);
- :func:`lobe_rrmse` -- relative RMSE of the cosine-weighted lobe over the hemisphere,
  solid-angle weighted: sqrt(Σ_b Ω_b Σ_c (a − m)²) / sqrt(Σ_b Ω_b Σ_c m²), with the
  reference's own noise floor sqrt(Σ Ω se²)/‖m‖ and the noise-corrected value
  sqrt(max(rRMSE² − floor², 0)) (E[(a − m̂)²] = (a − m)² + se², so the correction removes
  the reference noise in expectation);
- :func:`roughness_error`, :func:`orientation_error_deg` -- lobe width and orientation.
"""

from __future__ import annotations

import numpy as np

__all__ = ["relative_l1", "lobe_energy_errors", "lobe_rrmse", "roughness_error",
           "orientation_error_deg", "MIN_LOBE_FRACTION"]

#: A lobe's own errors are reported only when it carries at least this share of the
#: reference albedo (a lobe of 0.1 % has meaningless relative errors).
MIN_LOBE_FRACTION = 0.02


def relative_l1(a, m) -> float:
    """Σ|a − m| / Σ|m| over all entries (NaN when the reference is 0)."""
    a, m = np.asarray(a, np.float64), np.asarray(m, np.float64)
    den = np.sum(np.abs(m))
    return float(np.sum(np.abs(a - m)) / den) if den > 0 else float("nan")


def lobe_energy_errors(energy, reference, min_fraction: float = MIN_LOBE_FRACTION):
    """(per_lobe (K,), aggregate): relative errors of lobe energies energy (K, 3) against
    the MC depth-class albedos reference (K, 3); per-lobe entries are NaN for lobes with
    less than ``min_fraction`` of the total reference energy."""
    e, m = np.asarray(energy, np.float64), np.asarray(reference, np.float64)
    total = np.sum(m)
    per = np.array([relative_l1(e[k], m[k]) if np.sum(m[k]) >= min_fraction * total
                    else np.nan for k in range(m.shape[0])])
    return per, relative_l1(e, m)


def lobe_rrmse(analytic, reference, reference_se, solid_angle) -> dict:
    """Relative RMSE of binned lobes analytic, reference (n_theta, n_phi, 3) with the
    reference's standard errors, bins weighted by solid_angle (n_theta, n_phi).
    Returns {"rrmse", "floor", "corrected"}."""
    a, m = np.asarray(analytic, np.float64), np.asarray(reference, np.float64)
    se = np.asarray(reference_se, np.float64)
    om = np.asarray(solid_angle, np.float64)[..., None]
    norm = np.sqrt(np.sum(om * m * m))
    if not norm > 0:
        return {"rrmse": float("nan"), "floor": float("nan"), "corrected": float("nan")}
    r = np.sqrt(np.sum(om * (a - m) ** 2)) / norm
    floor = np.sqrt(np.sum(om * se * se)) / norm
    return {"rrmse": float(r), "floor": float(floor),
            "corrected": float(np.sqrt(max(r * r - floor * floor, 0.0)))}


def roughness_error(alpha_model, alpha_reference) -> float:
    """|α_model − α_ref| / α_ref."""
    return float(abs(alpha_model - alpha_reference) / alpha_reference)


def orientation_error_deg(psi_model, psi_reference) -> float:
    """Angle in [0, 90] degrees between two lobe axes given as angles (degrees) from x:
    axes are lines, so 0° and 180° are the same axis."""
    d = (float(psi_model) - float(psi_reference)) % 180.0
    return float(min(d, 180.0 - d))
