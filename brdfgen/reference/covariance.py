"""Twin of ``kernels/covariance.h``: symmetric 2×2 covariances in the projected disc.

A covariance [[a, b], [b, c]] is stored as the last axis (a, b, c).  Yamaguchi et al. 2019
§3: each layer's lobe is diag(h(α_x), h(α_y)) in its own frame, rotated into the surface
frame; output lobes are turned back into (α_u, α_v, orientation) by an eigen-decomposition.
"""

from __future__ import annotations

import numpy as np

from ..cl.headers import header_defines

__all__ = ["roughness_to_variance", "variance_to_roughness", "cov_rotated_diag",
           "cov_principal", "hg_variance", "H_ALPHA_MAX"]

#: α is clamped below 1 before h(α) = α^1.1/(1 − α^1.1) (Belcour's conversions.h clamps
#: to 0.9999), so h stays finite.
H_ALPHA_MAX = header_defines("covariance.h")["H_ALPHA_MAX"]


def roughness_to_variance(alpha):
    """h(α) = α^1.1 / (1 − α^1.1): Belcour 2018's linearised variance (docs/model.md §1.2),
    in which the variances of successive rough events add.  α in [0, 1]; h ≥ 0."""
    a = np.clip(np.asarray(alpha, np.float64), 0.0, H_ALPHA_MAX)
    with np.errstate(divide="ignore"):
        a11 = np.where(a > 0.0, np.exp(1.1 * np.log(np.where(a > 0.0, a, 1.0))), 0.0)
    return a11 / (1.0 - a11)


def variance_to_roughness(v):
    """h⁻¹(v) = (v / (1 + v))^(1/1.1), v clamped to ≥ 0; α in [0, 1)."""
    v = np.maximum(np.asarray(v, np.float64), 0.0)
    x = v / (1.0 + v)
    with np.errstate(divide="ignore"):
        return np.where(x > 0.0, np.exp(np.log(np.where(x > 0.0, x, 1.0)) / 1.1), 0.0)


def cov_rotated_diag(d1, d2, cos_phi, sin_phi):
    """R(φ) diag(d1, d2) R(φ)ᵀ as (a, b, c)."""
    c2, s2, cs = cos_phi * cos_phi, sin_phi * sin_phi, cos_phi * sin_phi
    d1, d2 = np.asarray(d1, np.float64), np.asarray(d2, np.float64)
    return np.stack(np.broadcast_arrays(c2 * d1 + s2 * d2, cs * (d1 - d2), s2 * d1 + c2 * d2), -1)


def cov_principal(cov):
    """Eigen-decomposition of (a, b, c): returns (λmax, λmin, cos ψ, sin ψ), ψ the angle of
    the λmax eigenvector from x.  λmax = m + hypot((a − c)/2, b) (no cancellation near
    isotropy); λmin is taken from det/λmax to avoid cancellation, the
    eigenvector from whichever of (b, λmax − a), (λmax − c, b) is better conditioned
    (docs/model.md §2.4); an isotropic Σ ∝ I gives ψ = 0 instead of a 0/0."""
    cov = np.asarray(cov, np.float64)
    a, b, c = cov[..., 0], cov[..., 1], cov[..., 2]
    m = 0.5 * (a + c)
    det = np.maximum(a * c - b * b, 0.0)
    lmax = m + np.hypot(0.5 * (a - c), b)   # m² − det without cancellation
    with np.errstate(divide="ignore", invalid="ignore"):
        lmin = np.where(lmax > 0.0, np.minimum(det / lmax, m), 0.0)
    vx = np.where(a < c, b, lmax - c)
    vy = np.where(a < c, lmax - a, b)
    n2 = vx * vx + vy * vy
    ok = n2 > 0.0
    inv = 1.0 / np.sqrt(np.where(ok, n2, 1.0))
    return lmax, np.maximum(lmin, 0.0), np.where(ok, vx * inv, 1.0), np.where(ok, vy * inv, 0.0)


def hg_variance(g):
    """σ_HG(g) = ((1 − g)/g)^0.8 / (1 + g): the h-space variance of Henyey–Greenstein
    forward scattering (docs/model.md §1.2, Photon's g_to_variance); g clamped to [1e-4, 1]."""
    g = np.clip(np.asarray(g, np.float64), 1e-4, 1.0)
    x = (1.0 - g) / g
    with np.errstate(divide="ignore"):
        p = np.where(x > 0.0, np.exp(0.8 * np.log(np.where(x > 0.0, x, 1.0))), 0.0)
    return p / (1.0 + g)
