"""Independent reference values of the LUT integrals: adaptive cubature over directions.

The LUT kernels integrate over microfacet normals with a fixed, breakpoint-split Gauss rule
(:mod:`brdfgen.reference.lut_quadrature`).  To measure their error, this module integrates
the same quantities the way their definitions read -- the BRDF/BTDF times |cos θo| over
the outgoing directions (the visible-normal density over normals, for TIR) -- built only
from the existing twins (``microfacet_reflection_dg``, ``microfacet_reflection_brdf``,
``dielectric_btdf``, ``ggx_vndf_pdf``), with scipy's adaptive Gauss–Kronrod cubature
(``scipy.integrate.cubature``).  Nothing is shared with the kernels' change of variables,
breakpoints or rule, so agreement tests both.  Slow (0.05–2 s per value); used by
``brdfgen bench lut`` and the slow tests.  It twins no kernel (an independent check of
them), so it lives here and not among the kernels' twins in :mod:`brdfgen.reference`.

Coordinates are centred on wi: a direction at angle γ from wi and azimuth β about it
(β = 0 toward the mirror direction).  Then c = wi·h is a function of γ alone, for
reflection (c = cos(γ/2)) and refraction (wi·wt = −1/η + c (c/η − cos θt)), so every
Fresnel and TIR kink is a line γ = const and becomes a box edge; the horizon is mapped onto
the edge of the β range (β = v·β_h(γ) or β_h(γ) + v(π − β_h(γ)), v ∈ [0, 1]).  Further box
edges go around the lobe peak at a few multiples of α so that narrow lobes are found.
"""

from __future__ import annotations

import numpy as np

from ..reference.lut_integrands import schlick_weight
from ..reference.lut_quadrature import (
    LUT_KIND_ALBEDO, LUT_KIND_DFG, LUT_KIND_DIELECTRIC, LUT_KIND_FGD, LUT_KIND_TIR,
    lut_critical_cos,
)
from ..reference.microfacet_ggx import ggx_vndf_pdf
from ..reference.microfacet_interface import (
    dielectric_btdf, microfacet_reflection_brdf, microfacet_reflection_dg,
)

__all__ = ["reference_cell", "reference_average"]

_SCALES = (0.25, 1.0, 4.0, 16.0)


class _Frame:
    """wi = (sinθi, 0, μ) and two unit vectors orthogonal to it: e1 toward the normal's
    side (the mirror direction is at β = 0), e2 = y."""

    def __init__(self, mu):
        self.mu = mu
        self.s = np.sqrt(max(1.0 - mu * mu, 0.0))
        self.wi = np.array([self.s, 0.0, mu])
        self.e1 = np.array([-mu, 0.0, self.s])
        self.e2 = np.array([0.0, 1.0, 0.0])

    def direction(self, gamma, beta):
        sg = np.sin(gamma)
        return (np.cos(gamma)[:, None] * self.wi + (sg * np.cos(beta))[:, None] * self.e1
                + (sg * np.sin(beta))[:, None] * self.e2)

    def beta_horizon(self, gamma):
        """β at which the direction (γ, β) crosses the horizon: z = μ cos γ + s sin γ cos β."""
        den = self.s * np.sin(gamma)
        with np.errstate(divide="ignore", invalid="ignore"):
            arg = np.where(den > 0.0, -self.mu * np.cos(gamma) / np.where(den > 0, den, 1.0),
                           np.where(np.cos(gamma) >= 0.0, -2.0, 2.0))
        return np.arccos(np.clip(arg, -1.0, 1.0))


def _edges(lo, hi, *points, around=(), widths=()):
    e = [lo, hi, *points]
    for p in around:
        for w in widths:
            e += [p - w, p + w]
    return np.unique(np.clip(np.asarray(e, np.float64), lo, hi))


def _integrate(frame, fn, gamma_edges, v_edges, upper, n_out, rtol, atol):
    """2 ∫∫ fn(directions) sin γ dγ dβ over the upper (z > 0) or lower hemisphere."""
    from scipy.integrate import cubature

    def mapped(x, g0, g1, v0, v1):
        # smoothstep in each box: a sqrt-type edge (Fresnel at the critical angle, the
        # horizon azimuth where the cone around wi touches it) becomes analytic
        xg, xv = x[:, 0], x[:, 1]
        g = g0 + (g1 - g0) * xg * xg * (3.0 - 2.0 * xg)
        v = v0 + (v1 - v0) * xv * xv * (3.0 - 2.0 * xv)
        jac = 36.0 * (g1 - g0) * (v1 - v0) * xg * (1.0 - xg) * xv * (1.0 - xv)
        bh = frame.beta_horizon(g)
        lo, hi = (np.zeros_like(bh), bh) if upper else (bh, np.full_like(bh, np.pi))
        beta = lo + v * (hi - lo)
        val = fn(frame.direction(g, beta))
        return val * (jac * (hi - lo) * np.sin(g))[:, None]

    total = np.zeros(n_out)
    for g0, g1 in zip(gamma_edges[:-1], gamma_edges[1:]):
        for v0, v1 in zip(v_edges[:-1], v_edges[1:]):
            if g1 > g0 and v1 > v0:
                res = cubature(mapped, [0.0, 0.0], [1.0, 1.0], rtol=rtol, atol=atol,
                               max_subdivisions=20000, args=(g0, g1, v0, v1))
                total += np.atleast_1d(res.estimate)
    return 2.0 * total


def reference_cell(kind, mu, alpha, eta=1.5, kappa=0.0, rtol=1e-9, atol=1e-10):
    """(v0, v1) of one LUT cell (definitions in lut_integrands.py), integrated adaptively;
    α must be > 0 (α = 0 has the closed form lut_smooth_limit)."""
    mu, alpha, eta, kappa = float(mu), float(alpha), float(eta), float(kappa)
    if not alpha > 0.0:
        raise ValueError("reference_cell needs alpha > 0")
    fr = _Frame(mu)
    theta_i = np.arccos(np.clip(mu, -1.0, 1.0))
    widths = [k * alpha for k in _SCALES]
    v_near = [0.0, 1.0] + [min(k * alpha, 0.5) for k in _SCALES]
    v_lo = np.unique(v_near)                       # peak at v = 0 (β = 0)
    cc = float(lut_critical_cos(eta))
    kinks = [np.pi / 2 - theta_i, np.pi / 2 + theta_i]

    if kind == LUT_KIND_TIR:
        if eta >= 1.0:
            return 1.0, 0.0

        def f_tir(h):
            p = ggx_vndf_pdf(np.broadcast_to(fr.wi, h.shape), h, alpha, alpha)
            return np.where(h @ fr.wi < cc, p, 0.0)[:, None]
        # normals with c = cos γ in (0, cc): γ from acos(cc) to π/2; D peaks at h = n (γ = θi)
        ge = _edges(np.arccos(cc), np.pi / 2, *kinks, around=[theta_i], widths=widths)
        loss = _integrate(fr, f_tir, ge, v_lo, True, 1, rtol, atol)[0]
        return 1.0 - loss, 0.0

    def refl(wo):
        wib = np.broadcast_to(fr.wi, wo.shape)
        if kind == LUT_KIND_ALBEDO:
            dg, _ = microfacet_reflection_dg(wib, wo, alpha, alpha)
            return (dg * wo[:, 2])[:, None]
        if kind == LUT_KIND_DFG:
            dg, wm = microfacet_reflection_dg(wib, wo, alpha, alpha)
            fc = schlick_weight(np.sum(wib * wm, -1))
            return np.stack([(1.0 - fc) * dg * wo[:, 2], fc * dg * wo[:, 2]], -1)
        f = microfacet_reflection_brdf(wib, wo, alpha, alpha, eta, kappa)
        return (f * wo[:, 2])[:, None]

    crit = [2.0 * np.arccos(cc)] if (eta < 1.0 and not kappa > 0.0) else []
    ge = _edges(0.0, np.pi, *kinks, *crit, around=[2.0 * theta_i], widths=widths)
    n_out = 2 if kind == LUT_KIND_DFG else 1
    r = _integrate(fr, refl, ge, v_lo, True, n_out, rtol, atol)
    if kind in (LUT_KIND_ALBEDO, LUT_KIND_FGD):
        return r[0], 0.0
    if kind == LUT_KIND_DFG:
        return r[0], r[1]
    if kind != LUT_KIND_DIELECTRIC:
        raise ValueError(f"unknown LUT kind {kind}")

    def trans(x, t0, t1, p0, p1):
        # spherical coordinates about z here: the generalised half vector -(wi + η wt) is
        # horizontal where wt.z = −μ/η, a jump of D (GGX has normals up to 90°) that is a
        # line θo = const; the Fresnel kinks are then curves the adaptive rule refines
        xt, xp = x[:, 0], x[:, 1]
        th = t0 + (t1 - t0) * xt * xt * (3.0 - 2.0 * xt)
        ph = p0 + (p1 - p0) * xp * xp * (3.0 - 2.0 * xp)
        jac = 36.0 * (t1 - t0) * (p1 - p0) * xt * (1.0 - xt) * xp * (1.0 - xp)
        st = np.sin(th)
        wo = np.stack([st * np.cos(ph), st * np.sin(ph), np.cos(th)], -1)
        f = dielectric_btdf(np.broadcast_to(fr.wi, wo.shape), wo, alpha, alpha, eta)
        return (f * np.abs(wo[:, 2]) * st * jac)[:, None]

    from scipy.integrate import cubature
    ct0 = np.sqrt(max(1.0 - (1.0 - mu * mu) / (eta * eta), 0.0))
    th_peak = np.pi - np.arccos(ct0)
    jump = [np.pi - np.arccos(mu / eta)] if mu < eta else []
    te = _edges(np.pi / 2, np.pi, *jump, around=[th_peak], widths=widths)
    pw = [w / max(np.sin(th_peak), 0.05) for w in widths]
    pe = _edges(0.0, np.pi, around=[np.pi], widths=pw)
    t = 0.0
    for t0, t1 in zip(te[:-1], te[1:]):
        for p0, p1 in zip(pe[:-1], pe[1:]):
            if t1 > t0 and p1 > p0:
                t += float(np.atleast_1d(cubature(
                    trans, [0.0, 0.0], [1.0, 1.0], rtol=rtol, atol=atol,
                    max_subdivisions=20000, args=(t0, t1, p0, p1)).estimate)[0])
    t *= 2.0
    return r[0], t


def reference_average(kind, alpha, eta=1.5, n_mu=40, **kw):
    """E_avg = 2 ∫ E(μ) μ dμ of the albedo (kind albedo) or of reflected + transmitted
    albedo (kind dielectric): Gauss–Legendre in t = sqrt μ (2μ dμ = 4t³ dt) over adaptive
    reference values of E."""
    x, w = np.polynomial.legendre.leggauss(n_mu)
    t, w = 0.5 * (x + 1.0), 0.5 * w
    total = 0.0
    for tj, wj in zip(t, w):
        v0, v1 = reference_cell(kind, tj * tj, alpha, eta, **kw)
        total += wj * 4.0 * tj ** 3 * (v0 + v1)
    return total
