"""Deterministic quadratures of the calibration (docs/calibrated.md).

- :func:`half_bin_quadrature`: points wo of a fixed incident direction wi covering the
  half-vector bins of the calibration table (kernels/calibration.h calibration_coords):
  sub-cells uniform in the bin coordinates (u = (1 − cos θh)^(1/4), φh), each the image
  wo = 2 (wi·h) h − wi of its centre h with the solid angle dωo = 4 (wi·h) dωh of its
  cell (Walter et al. 2007 eq. 14).  The analytic model's bin integrals ∫ f cos θo dωo
  and the bins' ∫ cos θo dωo come from it.
- :func:`top_lobe_quadrature`: points covering the top interface's own reflection lobe in
  the slope space of its GGX distribution (Heitz 2014 §5.2: D(h) dωh = P22(m) d²m / cos θh),
  Gauss–Legendre in slopes m = α tan(π t / 2) per axis of the layer's frame: the exact
  albedo of the sharpest lobe, which the half-vector bins need not resolve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..reference.calibration import calibration_azimuth

__all__ = ["PointSet", "half_bin_quadrature", "top_lobe_quadrature", "SUB_THETA", "SUB_PHI"]

#: Sub-cells per half-vector bin axis are chosen so that a bin grid has at least this many
#: sub-cells in u and in φh: 128 u-cells resolve a lobe of α = 0.005 at the pole
#: (u ∝ sqrt(θh) crowds them there), 256 φ-cells an anisotropic lobe of α_v = 0.005 down
#: to θh = 0.02.
SUB_THETA, SUB_PHI = 128, 256
#: Gauss–Legendre nodes per slope axis of the top-lobe quadrature.
TOP_NODES = 192


@dataclass
class PointSet:
    """Quadrature points ``wo`` (P, 3) for the fixed direction wi, each with its solid
    angle ``weight`` (sr) and its flat half-vector ``bin`` (-1 where not binned)."""

    wo: np.ndarray
    weight: np.ndarray
    bin: np.ndarray

    def integral(self, g, n_bins=None):
        """Σ g · weight (C,), or per bin (n_bins, C) when n_bins is given; g (P, C)."""
        g = np.asarray(g, np.float64) * self.weight[:, None]
        if n_bins is None:
            return g.sum(axis=0)
        return np.stack([np.bincount(self.bin, g[:, c], minlength=n_bins)
                         for c in range(g.shape[1])], -1)


def _azimuth_of(wi) -> float:
    return float(calibration_azimuth(wi[0], wi[1]))


def half_bin_quadrature(wi, n_theta_h: int, n_phi_h: int, relative: bool,
                        sub: tuple | None = None) -> PointSet:
    """Points for the half-vector bins of incident direction wi (3,) (above the horizon,
    incident azimuth already in [0, π) in absolute mode).  sub: sub-cells per bin
    (θ, φ); default enough for SUB_THETA × SUB_PHI over the grid."""
    wi = np.asarray(wi, np.float64)
    st = sub[0] if sub else max(2, -(-SUB_THETA // n_theta_h))
    sp = sub[1] if sub else max(2, -(-SUB_PHI // n_phi_h))
    nu, nphi = n_theta_h * st, n_phi_h * sp
    ue = np.arange(nu + 1) / nu
    cos_e = 1.0 - ue ** 4                     # u = (1 − cos θh)^(1/4)
    uc = 0.5 * (ue[:-1] + ue[1:])
    cos_c = 1.0 - uc ** 4
    sin_c = np.sqrt(np.maximum(1.0 - cos_c * cos_c, 0.0))
    dmu = cos_e[:-1] - cos_e[1:]
    phi = (np.arange(nphi) + 0.5) / nphi * 2.0 * np.pi
    if relative:
        phi = phi + _azimuth_of(wi) * (wi[0] ** 2 + wi[1] ** 2 > 0.0)
    C, P = np.meshgrid(cos_c, phi, indexing="ij")
    S = np.broadcast_to(sin_c[:, None], C.shape)
    h = np.stack([S * np.cos(P), S * np.sin(P), C], -1).reshape(-1, 3)
    dwh = np.repeat(dmu, nphi) * (2.0 * np.pi / nphi)
    d = h @ wi
    wo = 2.0 * d[:, None] * h - wi
    ok = (d > 0.0) & (wo[:, 2] > 0.0)
    it = np.repeat(np.arange(nu) // st, nphi)
    ip = np.tile(np.arange(nphi) // sp, nu)
    b = it * n_phi_h + ip
    wo = wo[ok] / np.linalg.norm(wo[ok], axis=1)[:, None]
    return PointSet(wo, 4.0 * d[ok] * dwh[ok], b[ok])


def top_lobe_quadrature(wi, alpha_x: float, alpha_y: float, cos_phi: float, sin_phi: float,
                        n: int = TOP_NODES) -> PointSet:
    """Points over the reflection lobe of one GGX interface (α_x, α_y, frame turned by φ)
    lit from wi: slopes m on a Gauss–Legendre grid of m = α tan(π t / 2) per axis, mapped to
    h = (−m_x, −m_y, 1)/‖·‖ and wo = 2 (wi·h) h − wi, weight dωo = 4 (wi·h) dωh; points
    with wi·h ≤ 0 or wo below the horizon are dropped.  ``bin`` is -1."""
    wi = np.asarray(wi, np.float64)
    t, wt = np.polynomial.legendre.leggauss(n)
    tn = np.tan(0.5 * np.pi * t)
    dm = 0.5 * np.pi * (1.0 + tn * tn) * wt        # d tan(πt/2) / dt · weight
    mx, my = alpha_x * tn, alpha_y * tn
    MX, MY = np.meshgrid(mx, my, indexing="ij")
    W = np.outer(alpha_x * dm, alpha_y * dm)
    hl = np.stack([-MX, -MY, np.ones_like(MX)], -1).reshape(-1, 3)
    norm = np.linalg.norm(hl, axis=1)
    hl /= norm[:, None]
    # dωh = cos³θh d²m (slope-space Jacobian)
    dwh = W.ravel() / norm ** 3
    h = np.stack([cos_phi * hl[:, 0] - sin_phi * hl[:, 1],
                  sin_phi * hl[:, 0] + cos_phi * hl[:, 1], hl[:, 2]], -1)
    d = h @ wi
    wo = 2.0 * d[:, None] * h - wi
    ok = (d > 0.0) & (wo[:, 2] > 0.0)
    wo = wo[ok] / np.linalg.norm(wo[ok], axis=1)[:, None]
    return PointSet(wo, 4.0 * d[ok] * dwh[ok], np.full(int(ok.sum()), -1, np.int64))
