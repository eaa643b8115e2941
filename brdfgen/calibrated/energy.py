"""The energy scale of the calibrated model (kernels/calibration.h
``calibration_energy_scale``; docs/calibrated.md "Energy").

f_c(wi, wo) = f_top + s(wi) s(wo) d(wi, wo), d = max(f + R, 0) − f_top: the top interface's
exact lobe f_top as it is, everything below it (d, the corrected deeper lobes) scaled by s
(RGB), tabulated on a grid of incident directions (x = sqrt(cos θ) uniform, and φ over
[0, π) for anisotropic stacks).  (The clamp max(·, 0) of the kernel acts only where
s s < 1 would leave a negative d below the top lobe's value, which d ≥ −f_top prevents.)
The directional albedo of f_c,

    A(w) = A_top(w) + s(w) Σ_g M(w, g) s_g,   M(w, g) = ∫ d(w, wo) cos θo W_g(wo) dωo,

is linear in the grid values s_g through the interpolation weights W_g of the grid, so
the quadrature of d is done once per direction (:func:`albedo_operator`) and the fit is
cheap.  s is fitted by the symmetric form of iterative proportional fitting (Sinkhorn's
scaling, s_g ← s_g ((T_g − A_top) / A_d)^½) so that A equals the albedo the walks
measured, T(w) (interpolated between incident nodes like the residual; directions beyond
the last θ node are not matched), and then capped so that A ≤ 1 − MARGIN at every grid
node and every midpoint between nodes: energy never exceeds 1 even where the analytic
model creates it.  The product s(wi) s(wo) keeps reciprocity, and the sharp top lobe,
which the walks only reproduce, is never rescaled.
"""

from __future__ import annotations

import numpy as np

from ..reference.calibration import calibration_azimuth, calibration_cell_periodic
from .quadrature import half_bin_quadrature, top_lobe_quadrature

__all__ = ["SCALE_THETA", "SCALE_PHI", "MARGIN", "MIN_COS", "scale_grid_weights",
           "scale_directions", "albedo_operator", "fit_energy_scale"]

#: Grid of the scale: nodes in x = sqrt(cos θ) (end points included) and, for anisotropic
#: stacks, in φ over [0, π).
SCALE_THETA, SCALE_PHI = 24, 4
#: Albedos are kept at or below 1 − MARGIN as computed (the quadrature is good to ~1e-4 up
#: to 89.99°, tests/test_calibrated.py).
MARGIN = 2e-4
#: The direction nearest the horizon is evaluated at this cosine (89.99°).
MIN_COS = float(np.cos(np.radians(89.99)))
#: Quadrature of the albedos: Gauss–Legendre nodes per slope axis for the top lobe and
#: half-vector cells for the rest (128 in u resolve deeper lobes down to α ≈ 0.005, as
#: the residual's quadrature, .quadrature.SUB_THETA; 128 in φh).
TOP_NODES = 96
BINS, SUB = (16, 32), (8, 4)
#: Fitting iterations, passes of the cap (the last one linear, see fit_energy_scale) and
#: the bounds on s.
ITERATIONS, CAP_PASSES = 60, 24
S_MIN, S_MAX = 0.2, 5.0


def scale_grid_weights(w, ns: int, nsp: int):
    """(index (…, 4), weight (…, 4)): the bilinear interpolation of the scale grid
    (kernels/calibration.h) at directions w (…, 3), as flat grid indices i·nsp + k."""
    w = np.asarray(w, np.float64)
    p = np.sqrt(np.maximum(w[..., 2], 0.0)) * (ns - 1)
    i0 = np.minimum(p.astype(np.int64), ns - 2)
    ti = np.minimum(p - i0, 1.0)
    if nsp > 1:
        sg = np.where((w[..., 1] < 0.0) | ((w[..., 1] == 0.0) & (w[..., 0] < 0.0)), -1.0, 1.0)
        phi = calibration_azimuth(sg * w[..., 0], sg * w[..., 1])
        k0, k1, tk = calibration_cell_periodic(phi / np.pi + 0.5 / nsp, nsp)
    else:
        k0 = k1 = np.zeros(p.shape, np.int64)
        tk = np.zeros(p.shape)
    idx = np.stack([i0 * nsp + k0, i0 * nsp + k1, (i0 + 1) * nsp + k0, (i0 + 1) * nsp + k1],
                   -1)
    wt = np.stack([(1 - ti) * (1 - tk), (1 - ti) * tk, ti * (1 - tk), ti * tk], -1)
    return idx, wt


def scale_directions(ns: int, nsp: int):
    """Directions (R, 3) where albedos are computed -- every grid node and every midpoint
    between neighbouring nodes -- and the flat grid index of each (-1 for midpoints)."""
    x = np.arange(2 * ns - 1) / (2.0 * (ns - 1))
    mu = np.maximum(x * x, MIN_COS)
    n_phi = 2 * nsp if nsp > 1 else 1
    phi = np.arange(n_phi) * np.pi / n_phi
    s = np.sqrt(1.0 - mu * mu)
    dirs = np.stack([s[:, None] * np.cos(phi)[None, :], s[:, None] * np.sin(phi)[None, :],
                     np.broadcast_to(mu[:, None], (mu.size, n_phi))], -1).reshape(-1, 3)
    ii, kk = np.meshgrid(np.arange(mu.size), np.arange(n_phi), indexing="ij")
    node = (ii % 2 == 0) & (kk % 2 == 0 if nsp > 1 else True)
    grid = np.where(node, (ii // 2) * nsp + (kk // 2 if nsp > 1 else 0), -1)
    return dirs, grid.ravel()


def albedo_operator(material, ev, packed, directions, ns: int, nsp: int,
                    batch: int = 24):
    """(M (R, ns·nsp, 3), A_top (R, 3)): M[r, g] = ∫ d(w_r, wo) cos θo W_g(wo) dωo of the
    unscaled calibrated model of ``packed`` (a table packed without scale) below the top
    lobe, d = max(f + R, 0) − f_top, on half-vector points (d is smooth: the top lobe
    cancels pointwise); A_top the top interface's albedo on its slope-space points."""
    top = material.interfaces[0]
    phi = np.radians(top.rotation_deg)
    out = np.zeros((len(directions), ns * nsp, 3))
    a_top = np.zeros((len(directions), 3))
    for b0 in range(0, len(directions), batch):
        group = directions[b0:b0 + batch]
        qt = [top_lobe_quadrature(w, top.alpha_x, top.alpha_y, np.cos(phi), np.sin(phi),
                                  TOP_NODES) for w in group]
        qh = [half_bin_quadrature(w, BINS[0], BINS[1], False, SUB) for w in group]
        wi_t = np.concatenate([np.broadcast_to(w, q.wo.shape) for w, q in zip(group, qt)])
        wi_h = np.concatenate([np.broadcast_to(w, q.wo.shape) for w, q in zip(group, qh)])
        wo_t = np.concatenate([q.wo for q in qt])
        wo = np.concatenate([q.wo for q in qh])
        gt = ev.top(wi_t, wo_t) * (wo_t[:, 2] * np.concatenate([q.weight for q in qt]))[:, None]
        owner_t = np.repeat(np.arange(len(group)), [q.wo.shape[0] for q in qt])
        for c in range(3):
            a_top[b0:b0 + len(group), c] = np.bincount(owner_t, gt[:, c], minlength=len(group))
        g = (ev.calibrated(packed, wi_h, wo) - ev.top(wi_h, wo)) * \
            (wo[:, 2] * np.concatenate([q.weight for q in qh]))[:, None]
        owner = np.repeat(np.arange(len(group)), [q.wo.shape[0] for q in qh])
        idx, wt = scale_grid_weights(wo, ns, nsp)
        key = (owner[:, None] * (ns * nsp) + idx).ravel()
        for c in range(3):
            vals = (wt * g[:, c:c + 1]).ravel()
            out[b0:b0 + len(group), :, c] = np.bincount(
                key, vals, minlength=len(group) * ns * nsp).reshape(len(group), ns * nsp)
    return out, a_top


def fit_energy_scale(operator, a_top, directions, grid, target, ns: int, nsp: int):
    """The scale grid (ns, nsp, 3) and the largest albedo before the cap.

    operator, a_top: :func:`albedo_operator`; directions, grid: :func:`scale_directions`;
    target (R, 3): the albedo each direction should have (NaN where free)."""
    n = ns * nsp
    idx, wt = scale_grid_weights(directions, ns, nsp)
    s = np.ones((n, 3))

    def at(values):          # interpolated grid values at the directions
        return np.einsum("rk,rkc->rc", wt, values[idx])

    def deep(values):        # the scaled albedo below the top lobe
        return at(values) * np.einsum("rgc,gc->rc", operator, values)

    nodes = grid >= 0
    g_of = grid[nodes]
    # the deeper lobes' share of the target (at least a trace: the walks' albedo cannot
    # be below the top lobe's but for their noise)
    t = target[nodes] - a_top[nodes]
    free = ~np.isfinite(t)
    t = np.where(free, 0.0, np.maximum(t, 1e-6))
    for _ in range(ITERATIONS):
        a = deep(s)[nodes]
        ratio = np.where(free | (a <= 0), 1.0, np.sqrt(t / np.where(a > 0, a, 1.0)))
        s[g_of] = np.clip(s[g_of] * ratio, S_MIN, S_MAX)
    worst = float(np.max(a_top + deep(s)))
    # the cap: every computed albedo (nodes and midpoints) at most 1 − MARGIN
    # The deeper albedo is about quadratic in s (s(wi) times ∫ s(wo) …), so a node's
    # factor is (room / A)^½, the fit's own symmetric step: the linear room / A would
    # square the cut and darken the neighbourhood of every capped direction (to ≈ 0.77
    # where the unscaled albedo is 1.3, tests/test_calibrated.py test13).  Passes repeat
    # until nothing is over; a last pass, if one is needed, cuts linearly.
    room = np.maximum(1.0 - MARGIN - a_top, 0.0)
    for p in range(CAP_PASSES):
        a = deep(s)
        over = a > room
        if not np.any(over):
            break
        power = 1.0 if p == CAP_PASSES - 1 else 0.5
        factor = np.ones((n, 3))
        for r, c in zip(*np.nonzero(over)):
            for g in idx[r][wt[r] > 0]:
                factor[g, c] = min(factor[g, c], (room[r, c] / a[r, c]) ** power)
        s = s * factor
    return s.reshape(ns, nsp, 3), worst
