"""Twin of ``kernels/calibration.h``: the calibrated model's tabulated residual, its
reciprocal combination, the energy guard and the walk binning (docs/calibrated.md).

Vectorised over direction arrays (..., 3); ``calib`` is the packed float64 table of
:meth:`brdfgen.calibrated.Calibration.pack`.
"""

from __future__ import annotations

import numpy as np

from ..cl.headers import header_defines

__all__ = ["CALIB_N_THETA", "CALIB_N_PHI", "CALIB_N_THETA_H", "CALIB_N_PHI_H",
           "CALIB_RELATIVE", "CALIB_AZ_ABSOLUTE", "CALIB_AZ_RELATIVE", "CALIB_AZ_TURNED",
           "CALIB_N_SCALE_THETA", "CALIB_N_SCALE_PHI", "CALIB_HEADER",
           "CALIB_MC_TAG", "CALIB_TWO_PI", "CALIB_HALF_PI", "calibration_atan01", "calibration_azimuth", "calibration_half_u",
           "calibration_coords", "calibration_bin", "calibration_cell",
           "calibration_cell_periodic", "calibration_node", "calibration_node_value",
           "calibration_lookup", "calibration_residual", "calibration_energy_scale",
           "calibrated_brdf"]

_H = header_defines("calibration.h")
CALIB_N_THETA = _H["CALIB_N_THETA"]
CALIB_N_PHI = _H["CALIB_N_PHI"]
CALIB_N_THETA_H = _H["CALIB_N_THETA_H"]
CALIB_N_PHI_H = _H["CALIB_N_PHI_H"]
CALIB_RELATIVE = _H["CALIB_RELATIVE"]
#: Azimuth modes of the half-vector bins (kernels/calibration.h): φh from x with φ nodes;
#: from the incident azimuth without φ nodes (isotropic); from it with φ nodes.
CALIB_AZ_ABSOLUTE = _H["CALIB_AZ_ABSOLUTE"]
CALIB_AZ_RELATIVE = _H["CALIB_AZ_RELATIVE"]
CALIB_AZ_TURNED = _H["CALIB_AZ_TURNED"]
CALIB_N_SCALE_THETA = _H["CALIB_N_SCALE_THETA"]
CALIB_N_SCALE_PHI = _H["CALIB_N_SCALE_PHI"]
CALIB_HEADER = _H["CALIB_HEADER"]
#: The Philox tag of the calibration walks (kernels/mc_rng.h's counter word 3).
CALIB_MC_TAG = _H["CALIB_MC_TAG"]
CALIB_TWO_PI = _H["CALIB_TWO_PI"]
CALIB_HALF_PI = _H["CALIB_HALF_PI"]

_TWO_PI = CALIB_TWO_PI
_ATAN_COEFFS = (0.99997722, -0.33262283, 0.19354034, -0.11642635, 0.05264719, -0.01171907)


def calibration_atan01(t):
    """atan(t) for t ∈ [0, 1] by the kernel's odd polynomial (|error| ≤ 1.7e-6 rad)."""
    t = np.asarray(t, np.float64)
    t2 = t * t
    c = _ATAN_COEFFS
    return t * (c[0] + t2 * (c[1] + t2 * (c[2] + t2 * (c[3] + t2 * (c[4] + t2 * c[5])))))


def calibration_azimuth(x, y):
    """Azimuth of (x, y) in [0, 2π) (0 at the origin), within 1.7e-6 rad of atan2."""
    x, y = np.broadcast_arrays(np.asarray(x, np.float64), np.asarray(y, np.float64))
    ax, ay = np.abs(x), np.abs(y)
    hi, lo = np.maximum(ax, ay), np.minimum(ax, ay)
    ok = hi > 0.0
    a = calibration_atan01(np.where(ok, lo / np.where(ok, hi, 1.0), 0.0))
    a = np.where(ay > ax, CALIB_HALF_PI - a, a)
    a = np.where(x < 0.0, np.pi - a, a)
    a = np.where(y < 0.0, _TWO_PI - a, a)
    return np.where(ok & (a < _TWO_PI), a, 0.0)


def calibration_half_u(h):
    """u = (1 − cos θh)^(1/4) ∈ [0, 1] of unit half vectors h (..., 3): the polar bin
    coordinate, with 1 − cos θh as sin²θh / (1 + cos θh)."""
    h = np.asarray(h, np.float64)
    d = (h[..., 0] ** 2 + h[..., 1] ** 2) / (1.0 + np.maximum(h[..., 2], 0.0))
    return np.sqrt(np.sqrt(np.minimum(d, 1.0)))


def calibration_coords(wi, wo, relative):
    """(phi_i, u, phi_h) of pairs (wi incident) in azimuth mode ``relative``
    (CALIB_AZ_*; False/True read as absolute/relative): the half-turn-folded incident
    azimuth (absolute and turned modes; 0 in relative mode), the half vector's polar
    coordinate and its azimuth from x (absolute) or from the incident azimuth (relative,
    turned)."""
    wi = np.asarray(wi, np.float64)
    wo = np.asarray(wo, np.float64)
    h = wi + wo
    len2 = np.sum(h * h, axis=-1)
    ok = len2 > 0.0
    h = np.where(ok[..., None], h / np.sqrt(np.where(ok, len2, 1.0))[..., None],
                 np.array([1.0, 0.0, 0.0]))
    u = calibration_half_u(h)
    sg = np.where((wi[..., 1] < 0.0) | ((wi[..., 1] == 0.0) & (wi[..., 0] < 0.0)), -1.0, 1.0)
    if relative:
        r2 = wi[..., 0] ** 2 + wi[..., 1] ** 2
        has = r2 > 0.0
        inv = 1.0 / np.sqrt(np.where(has, r2, 1.0))
        c = np.where(has, wi[..., 0] * inv, 1.0)
        s = np.where(has, wi[..., 1] * inv, 0.0)
        phi_h = calibration_azimuth(c * h[..., 0] + s * h[..., 1],
                                    c * h[..., 1] - s * h[..., 0])
        phi_i = calibration_azimuth(sg * wi[..., 0], sg * wi[..., 1]) \
            if int(relative) == CALIB_AZ_TURNED else np.zeros(u.shape)
        return phi_i, u, phi_h
    phi_i = calibration_azimuth(sg * wi[..., 0], sg * wi[..., 1])
    phi_h = calibration_azimuth(sg * h[..., 0], sg * h[..., 1])
    return phi_i, u, phi_h


def calibration_bin(wi, wo, n_theta_h, n_phi_h, relative):
    """Flat (θh, φh) bin index (int64) of exit directions wo of walks from wi."""
    _, u, phi_h = calibration_coords(wi, wo, relative)
    it = np.minimum((u * n_theta_h).astype(np.int64), n_theta_h - 1)
    ip = np.minimum((phi_h * (n_phi_h / _TWO_PI)).astype(np.int64), n_phi_h - 1)
    return it * n_phi_h + ip


def calibration_cell(x, n):
    """(i0, i1, t): linear interpolation among n cell centres of [0, 1], clamped."""
    p = np.asarray(x, np.float64) * n - 0.5
    low = ~(p > 0.0)
    high = p >= n - 1
    k = np.clip(np.floor(np.where(low | high, 0.0, p)).astype(np.int64), 0, max(n - 2, 0))
    t = np.where(low | high, 0.0, p - k)
    i0 = np.where(low, 0, np.where(high, n - 1, k))
    i1 = np.where(low, 0, np.where(high, n - 1, k + 1))
    return i0, i1, t


def calibration_cell_periodic(x, n):
    """(i0, i1, t) around a circle of n cells of period 1."""
    p = np.asarray(x, np.float64) * n - 0.5
    f = np.floor(p)
    t = p - f
    k = np.mod(f.astype(np.int64), n)
    return k, (k + 1) % n, t


def calibration_node(mu, n, cos_theta):
    """(j0, j1, t): position of cos θ among the descending node cosines mu[:n]."""
    mu = np.asarray(mu, np.float64)[:n]
    c = np.asarray(cos_theta, np.float64)
    if n < 2:
        z = np.zeros(c.shape, np.int64)
        return z, z, np.zeros(c.shape)
    first = ~(c < mu[0])
    last = ~(c > mu[n - 1]) & ~first
    # j: the last node with mu[j] >= c, among 0 .. n - 2
    j = np.clip(np.sum(mu[None, 1:n - 1] >= c.reshape(-1, 1), axis=1).reshape(c.shape),
                0, n - 2)
    t = (mu[j] - c) / (mu[j] - mu[j + 1])
    j0 = np.where(first, 0, np.where(last, n - 1, j))
    j1 = np.where(first, 0, np.where(last, n - 1, j + 1))
    return j0, j1, np.where(first | last, 0.0, t)


def calibration_node_value(res, j, k, nj, nh, np_, a0, a1, ta, b0, b1, tb):
    """Residual (..., 3) of incident nodes (j, k) at bin positions: certainty-weighted
    (normalized convolution) bilinear interpolation; 0 where the four certainties are 0."""
    r = np.asarray(res, np.float64).reshape(-1, nj, nh, np_, 4)
    ta, tb = np.asarray(ta), np.asarray(tb)
    corners = ((a0, b0, (1.0 - ta) * (1.0 - tb)), (a0, b1, (1.0 - ta) * tb),
               (a1, b0, ta * (1.0 - tb)), (a1, b1, ta * tb))
    v = sum(w[..., None] * r[j, k, a, b, :3] for a, b, w in corners)
    c = sum(w * r[j, k, a, b, 3] for a, b, w in corners)
    ok = c > 0.0
    return np.where(ok[..., None], v / np.where(ok, c, 1.0)[..., None], 0.0)


def _sizes(calib):
    c = np.asarray(calib, np.float64)
    return (int(c[CALIB_N_THETA]), int(c[CALIB_N_PHI]), int(c[CALIB_N_THETA_H]),
            int(c[CALIB_N_PHI_H]), int(c[CALIB_RELATIVE]))


def calibration_lookup(calib, wi, wo):
    """One-sided residual R(wi → wo) (..., 3) in 1/sr."""
    calib = np.asarray(calib, np.float64)
    ni, nj, nh, np_, relative = _sizes(calib)
    mu = calib[CALIB_HEADER:CALIB_HEADER + ni]
    res = calib[CALIB_HEADER + ni:CALIB_HEADER + ni + ni * nj * nh * np_ * 4]
    wi = np.asarray(wi, np.float64)
    phi_i, u, phi_h = calibration_coords(wi, wo, relative)
    a0, a1, ta = calibration_cell(u, nh)
    b0, b1, tb = calibration_cell_periodic(phi_h / _TWO_PI, np_)
    j0, j1, tj = calibration_node(mu, ni, wi[..., 2])
    if nj > 1:
        k0, k1, tk = calibration_cell_periodic(phi_i / np.pi + 0.5 / nj, nj)
    else:
        k0 = k1 = np.zeros(u.shape, np.int64)
        tk = np.zeros(u.shape)

    # turned mode: normal incidence has no azimuth to turn with; its node was walked once
    # (at z, binned from x), so the rows of that node are looked up with the half vector's
    # azimuth from x, not folded by the half turn
    nb0, nb1, ntb = b0, b1, tb
    if relative == CALIB_AZ_TURNED and mu[0] >= 1.0:
        wo = np.asarray(wo, np.float64)
        phi_abs = calibration_azimuth(wi[..., 0] + wo[..., 0], wi[..., 1] + wo[..., 1])
        c0, c1, ct = calibration_cell_periodic(phi_abs / _TWO_PI, np_)
        at_normal = j0 == 0
        nb0, nb1, ntb = (np.where(at_normal, c0, b0), np.where(at_normal, c1, b1),
                         np.where(at_normal, ct, tb))

    def node(j, k, b0, b1, tb):
        return calibration_node_value(res, j, k, nj, nh, np_, a0, a1, ta, b0, b1, tb)
    tj, tk = tj[..., None], tk[..., None]
    return ((1.0 - tj) * ((1.0 - tk) * node(j0, k0, nb0, nb1, ntb)
                          + tk * node(j0, k1, nb0, nb1, ntb))
            + tj * ((1.0 - tk) * node(j1, k0, b0, b1, tb) + tk * node(j1, k1, b0, b1, tb)))


def calibration_residual(calib, wi, wo):
    """[cos θo R(wi → wo) + cos θi R(wo → wi)] / (cos θi + cos θo); 0 unless both
    directions are above the horizon."""
    wi, wo = np.broadcast_arrays(np.asarray(wi, np.float64), np.asarray(wo, np.float64))
    ci, co = wi[..., 2:3], wo[..., 2:3]
    above = (ci > 0.0) & (co > 0.0)
    a = calibration_lookup(calib, wi, wo)
    b = calibration_lookup(calib, wo, wi)
    den = np.where(above, ci + co, 1.0)
    return np.where(above, (co * a + ci * b) / den, 0.0)


def calibration_energy_scale(calib, w):
    """Energy scale s(w) (..., 3) (RGB; 1 without a scale table)."""
    calib = np.asarray(calib, np.float64)
    w = np.asarray(w, np.float64)
    ni, nj, nh, np_, _ = _sizes(calib)
    ns, nsp = int(calib[CALIB_N_SCALE_THETA]), int(calib[CALIB_N_SCALE_PHI])
    if ns < 2:
        return np.ones(w.shape[:-1] + (3,))
    off = CALIB_HEADER + ni + ni * nj * nh * np_ * 4
    scale = calib[off:off + ns * nsp * 3].reshape(ns, nsp, 3)
    p = np.sqrt(np.maximum(w[..., 2], 0.0)) * (ns - 1)
    i0 = np.minimum(p.astype(np.int64), ns - 2)
    ti = np.minimum(p - i0, 1.0)[..., None]
    if nsp > 1:
        sg = np.where((w[..., 1] < 0.0) | ((w[..., 1] == 0.0) & (w[..., 0] < 0.0)), -1.0, 1.0)
        phi = calibration_azimuth(sg * w[..., 0], sg * w[..., 1])
        k0, k1, tk = calibration_cell_periodic(phi / np.pi + 0.5 / nsp, nsp)
    else:
        k0 = k1 = np.zeros(p.shape, np.int64)
        tk = np.zeros(p.shape)
    tk = np.asarray(tk)[..., None]
    return ((1.0 - ti) * ((1.0 - tk) * scale[i0, k0] + tk * scale[i0, k1])
            + ti * ((1.0 - tk) * scale[i0 + 1, k0] + tk * scale[i0 + 1, k1]))


def calibrated_brdf(calib, f, f_top, wi, wo):
    """max(f_top + s(wi) s(wo) (max(f + R, 0) − f_top), 0) (..., 3) from the analytic value
    f and the top interface's exact lobe f_top; f where a direction is at or below the
    horizon."""
    wi, wo = np.broadcast_arrays(np.asarray(wi, np.float64), np.asarray(wo, np.float64))
    f = np.asarray(f, np.float64)
    f_top = np.asarray(f_top, np.float64)
    above = (wi[..., 2:3] > 0.0) & (wo[..., 2:3] > 0.0)
    g = np.maximum(f + calibration_residual(calib, wi, wo), 0.0)
    s = calibration_energy_scale(calib, wi) * calibration_energy_scale(calib, wo)
    return np.where(above, np.maximum(f_top + s * (g - f_top), 0.0), f)
