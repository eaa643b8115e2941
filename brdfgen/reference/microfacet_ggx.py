"""Twin of ``kernels/microfacet_ggx.h``: anisotropic GGX D, Λ, G1, G2 and VNDF sampling.

Directions are unit vectors (..., 3) in the frame of the layer that owns (alpha_x,
alpha_y).  References: Walter et al. 2007 (D), Heitz 2014 (Λ, height-correlated G2, the
visible-normal distribution), Heitz 2018 (VNDF sampling).
"""

from __future__ import annotations

import numpy as np

from .frame import dot, safe_sqrt

__all__ = [
    "ggx_d", "ggx_d_xyz", "smith_g2_over_cos_xyz", "ggx_projected_q", "ggx_lambda", "smith_g1", "smith_g2", "smith_g2_over_cos",
    "ggx_vndf_pdf",
    "sample_ggx_vndf",
]


def ggx_d_xyz(x, y, z, alpha_x, alpha_y):
    """ggx_d of wm = (x, y, z) given by components."""
    return ggx_d(np.stack(np.broadcast_arrays(x, y, z), -1), alpha_x, alpha_y)


def ggx_d(wm, alpha_x, alpha_y):
    """D(wm) = 1 / (π αx αy (x²/αx² + y²/αy² + z²)²) in 1/sr; 0 for wm.z ≤ 0."""
    wm = np.asarray(wm, np.float64)
    t = (wm[..., 0] / alpha_x) ** 2 + (wm[..., 1] / alpha_y) ** 2 + wm[..., 2] ** 2
    with np.errstate(divide="ignore"):
        d = 1.0 / (np.pi * alpha_x * alpha_y * t * t)
    return np.where(wm[..., 2] > 0.0, d, 0.0)


def ggx_projected_q(w, alpha_x, alpha_y):
    """q = αx² x² + αy² y² (= α(φ)² sin²θ)."""
    w = np.asarray(w, np.float64)
    return (alpha_x * w[..., 0]) ** 2 + (alpha_y * w[..., 1]) ** 2


def ggx_lambda(w, alpha_x, alpha_y):
    """Smith Λ(w) = q / (2|z| (|z| + sqrt(z² + q))); +inf at z = 0."""
    w = np.asarray(w, np.float64)
    z = np.abs(w[..., 2])
    q = ggx_projected_q(w, alpha_x, alpha_y)
    with np.errstate(divide="ignore", invalid="ignore"):
        return q / (2.0 * z * (z + np.sqrt(z * z + q)))


def smith_g1(w, alpha_x, alpha_y):
    """G1(w) = 2|z| / (|z| + sqrt(z² + q)), in [0, 1]."""
    w = np.asarray(w, np.float64)
    z = np.abs(w[..., 2])
    denom = z + np.sqrt(z * z + ggx_projected_q(w, alpha_x, alpha_y))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(denom > 0.0, 2.0 * z / denom, 0.0)


def smith_g2(wi, wo, alpha_x, alpha_y):
    """Height-correlated G2 = 1/(1 + Λi + Λo) = 2|zi||zo| / (|zo| si + |zi| so)."""
    wi = np.asarray(wi, np.float64)
    wo = np.asarray(wo, np.float64)
    zi = np.abs(wi[..., 2])
    zo = np.abs(wo[..., 2])
    si = np.sqrt(zi * zi + ggx_projected_q(wi, alpha_x, alpha_y))
    so = np.sqrt(zo * zo + ggx_projected_q(wo, alpha_x, alpha_y))
    denom = zo * si + zi * so
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(denom > 0.0, 2.0 * zi * zo / denom, 0.0)


def smith_g2_over_cos_xyz(xi, yi, zi, xo, yo, zo, alpha_x, alpha_y):
    """smith_g2_over_cos of wi = (xi, yi, zi), wo = (xo, yo, zo) given by components."""
    return smith_g2_over_cos(np.stack(np.broadcast_arrays(xi, yi, zi), -1),
                             np.stack(np.broadcast_arrays(xo, yo, zo), -1), alpha_x, alpha_y)


def smith_g2_over_cos(wi, wo, alpha_x, alpha_y):
    """G2 / (|cos θi| |cos θo|) = 2 / (|zo| si + |zi| so), without the underflow of the
    product of two tiny cosines; 0 when both are exactly grazing."""
    wi = np.asarray(wi, np.float64)
    wo = np.asarray(wo, np.float64)
    zi = np.abs(wi[..., 2])
    zo = np.abs(wo[..., 2])
    si = np.sqrt(zi * zi + ggx_projected_q(wi, alpha_x, alpha_y))
    so = np.sqrt(zo * zo + ggx_projected_q(wo, alpha_x, alpha_y))
    denom = zo * si + zi * so
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(denom > 0.0, 2.0 / np.where(denom > 0.0, denom, 1.0), 0.0)


def ggx_vndf_pdf(w, wm, alpha_x, alpha_y):
    """D_w(wm) = G1(w) max(0, w·wm) D(wm) / cos θ_w in 1/sr; 0 for w.z ≤ 0."""
    w = np.asarray(w, np.float64)
    wdm = dot(w, wm)
    ok = (w[..., 2] > 0.0) & (wdm > 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        p = smith_g1(w, alpha_x, alpha_y) * wdm * ggx_d(wm, alpha_x, alpha_y) / w[..., 2]
    return np.where(ok, p, 0.0)


def sample_ggx_vndf(w, alpha_x, alpha_y, u1, u2):
    """Visible normal for w (z > 0) from uniforms (u1, u2) ∈ [0, 1)², Heitz 2018 listing 1."""
    w = np.asarray(w, np.float64)
    u1 = np.asarray(u1, np.float64)
    u2 = np.asarray(u2, np.float64)
    vh = np.stack(np.broadcast_arrays(alpha_x * w[..., 0], alpha_y * w[..., 1], w[..., 2]), -1)
    vh = vh / np.sqrt(dot(vh, vh))[..., None]
    len2 = vh[..., 0] ** 2 + vh[..., 1] ** 2
    inv = 1.0 / np.sqrt(np.where(len2 > 0.0, len2, 1.0))
    t1 = np.where((len2 > 0.0)[..., None],
                  np.stack([-vh[..., 1] * inv, vh[..., 0] * inv, np.zeros_like(inv)], -1),
                  np.array([1.0, 0.0, 0.0]))
    t2 = np.cross(vh, t1)
    r = np.sqrt(u1)
    phi = 2.0 * np.pi * u2
    p1 = r * np.cos(phi)
    p2 = r * np.sin(phi)
    blend = 0.5 * (1.0 + vh[..., 2])
    p2 = (1.0 - blend) * safe_sqrt(1.0 - p1 * p1) + blend * p2
    nh = (p1[..., None] * t1 + p2[..., None] * t2
          + safe_sqrt(1.0 - p1 * p1 - p2 * p2)[..., None] * vh)
    ne = np.stack(np.broadcast_arrays(alpha_x * nh[..., 0], alpha_y * nh[..., 1],
                                      np.maximum(0.0, nh[..., 2])), -1)
    return ne / np.sqrt(dot(ne, ne))[..., None]
