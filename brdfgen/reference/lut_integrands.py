"""Twin of ``kernels/lut_integrands.h``: what each LUT integrates, and the cell integral.

For the incident direction wi = (sqrt(1 − μ²), 0, μ) of a cell and a microfacet normal h
(c = wi·h, wr = 2c h − wi the reflected and wt the refracted direction), every LUT value is

    ∫ D(h) cos θh · (c / (μ cos θh)) · g(h) dωh,

the directional-albedo integral ∫ f cos θo dωo written over h (dωo = 4c dωh), with g per
kind (G2 height-correlated, docs/design.md §1):

=================  ====================================================================
albedo             G2(wi, wr)                                   [wr.z > 0]
dfg                (1 − Fc) G2(wi, wr), Fc G2(wi, wr)           Fc = (1 − c)^5
fgd                F(c; η, κ) G2(wi, wr)                        exact Fresnel
dielectric         F(c; η) G2(wi, wr),  (1 − F) G2(wi, wt)      [wt.z < 0, no TIR]
tir (loss L)       G1(wi)                                       [0 < c < cos θc]
dielectric_rt      as dielectric; for η < 1 the cell's μ is the transmitted cosine
=================  ====================================================================

(the tir integrand with G1 instead of G2 is the visible-normal distribution D_wi(h) of
Heitz 2014 eq. 2, so L is the share of the visible normals meeting the light beyond the
critical angle and τ = 1 − L).  The factor G/μ is evaluated in closed form
(:func:`smith_g2_over_cos_i`), so μ = 0 is a regular point.
"""

from __future__ import annotations

import numpy as np

from ..cl.headers import header_defines
from .fresnel import fresnel_conductor, fresnel_dielectric
from .frame import dot, refract
from .microfacet_ggx import ggx_projected_q
from .lut_quadrature import (
    LUT_KIND_ALBEDO, LUT_KIND_DFG, LUT_KIND_DIELECTRIC, LUT_KIND_DIELECTRIC_RT, LUT_KIND_FGD,
    LUT_KIND_TIR,
    lut_azimuth_breaks, lut_azimuth_node, lut_critical_cos, lut_geometric_weight,
    lut_half_vector, lut_incident, lut_radial_breaks, lut_radial_node,
)

__all__ = ["smith_g2_over_cos_i", "smith_g1_over_cos_i", "lut_matched_g2_over_cos_i",
           "schlick_weight", "lut_fresnel", "lut_integrand", "lut_smooth_limit",
           "lut_exit_incident_cosine", "lut_exit_smooth_limit", "lut_cell_integral", "LUT_FGD_MOMENTS",
           "lut_fgd_c_rule", "lut_legendre_accumulate", "lut_cell_moments", "lut_fgd_weights",
           "lut_fgd_from_weights"]


def smith_g2_over_cos_i(wi, wo, alpha):
    """Height-correlated G2(wi, wo) / |cos θi| = 2|zo| / (|zo| si + |zi| so),
    s = sqrt(z² + α²(x² + y²)) (isotropic α): finite at zi = 0, 0 when both are grazing."""
    wi, wo = np.asarray(wi, np.float64), np.asarray(wo, np.float64)
    zi, zo = np.abs(wi[..., 2]), np.abs(wo[..., 2])
    si = np.sqrt(zi * zi + ggx_projected_q(wi, alpha, alpha))
    so = np.sqrt(zo * zo + ggx_projected_q(wo, alpha, alpha))
    den = zo * si + zi * so
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(den > 0.0, 2.0 * zo / np.where(den > 0.0, den, 1.0), 0.0)


def smith_g1_over_cos_i(wi, alpha):
    """G1(wi) / |cos θi| = 2 / (|zi| + si); 0 if wi is grazing on a smooth surface."""
    wi = np.asarray(wi, np.float64)
    zi = np.abs(wi[..., 2])
    den = zi + np.sqrt(zi * zi + ggx_projected_q(wi, alpha, alpha))
    with np.errstate(divide="ignore"):
        return np.where(den > 0.0, 2.0 / np.where(den > 0.0, den, 1.0), 0.0)


def lut_matched_g2_over_cos_i(wi, alpha):
    """G2(wi, −wi) / |cos θi| = 1 / si, the transmission of an index-matched interface
    (η = 1, wt = −wi); its value at grazing incidence is its limit zi → 0+ (1/α); 0 if
    si = 0."""
    wi = np.asarray(wi, np.float64)
    zi = np.abs(wi[..., 2])
    si = np.sqrt(zi * zi + ggx_projected_q(wi, alpha, alpha))
    with np.errstate(divide="ignore"):
        return np.where(si > 0.0, 1.0 / np.where(si > 0.0, si, 1.0), 0.0)


def schlick_weight(c):
    """Fc = (1 − c)^5 with c = VoH clamped to [0, 1] (Schlick 1994 as Karis 2013 and
    Filament use it: F = F0 (1 − Fc) + F90 Fc), multiplied out."""
    m = 1.0 - np.clip(np.asarray(c, np.float64), 0.0, 1.0)
    m2 = m * m
    return m2 * m2 * m


def lut_fresnel(c, eta, kappa):
    """Exact Fresnel of the FGD LUT: conductor for κ > 0, dielectric (with TIR) for κ = 0,
    the same choice as microfacet_reflection_brdf."""
    kappa = np.asarray(kappa, np.float64)
    return np.where(kappa > 0.0, fresnel_conductor(c, eta, kappa), fresnel_dielectric(c, eta))


def lut_integrand(kind, wi, h, alpha, eta, kappa):
    """(g0, g1) of the table above for normals h (..., 3)."""
    wi, h = np.asarray(wi, np.float64), np.asarray(h, np.float64)
    c = dot(wi, h)
    wr = 2.0 * c[..., None] * h - wi
    g_r = np.where(wr[..., 2] > 0.0, smith_g2_over_cos_i(wi, wr, alpha), 0.0)
    zero = np.zeros_like(g_r)
    if kind == LUT_KIND_ALBEDO:
        return g_r, zero
    if kind == LUT_KIND_DFG:
        fc = schlick_weight(c)
        return (1.0 - fc) * g_r, fc * g_r
    if kind == LUT_KIND_FGD:
        return lut_fresnel(c, eta, kappa) * g_r, zero
    if kind in (LUT_KIND_DIELECTRIC, LUT_KIND_DIELECTRIC_RT):
        f = fresnel_dielectric(np.maximum(c, 0.0), eta)
        ok, wt = refract(wi, h, np.broadcast_to(eta, c.shape))
        g_t = np.where(ok & (wt[..., 2] < 0.0) & (c > 0.0), smith_g2_over_cos_i(wi, wt, alpha),
                       0.0)
        if kind == LUT_KIND_DIELECTRIC_RT:
            # no interface at η = 1: F = 0, wt = −wi (the limit μ → 0+ at grazing incidence)
            matched = np.broadcast_to(np.asarray(eta) == 1.0, c.shape)
            g_t = np.where(matched, np.where(c > 0.0, lut_matched_g2_over_cos_i(wi, alpha),
                                             0.0), g_t)
            return np.where(matched, 0.0, f * g_r), np.where(matched, 1.0, 1.0 - f) * g_t
        return f * g_r, (1.0 - f) * g_t
    if kind == LUT_KIND_TIR:
        cc = lut_critical_cos(eta)
        inside = (c > 0.0) & (c < cc)
        return np.where(inside, smith_g1_over_cos_i(wi, alpha), 0.0), zero
    raise ValueError(f"unknown LUT kind {kind}")


def lut_smooth_limit(kind, mu, eta, kappa):
    """(v0, v1) at α = 0: the lobe is the mirror direction, G2 = 1, c = μ."""
    mu = np.asarray(mu, np.float64)
    eta, kappa = np.broadcast_arrays(np.asarray(eta, np.float64), np.asarray(kappa, np.float64))
    zero = np.zeros(np.broadcast(mu, eta).shape)
    if kind == LUT_KIND_ALBEDO:
        return zero + 1.0, zero
    if kind == LUT_KIND_DFG:
        fc = schlick_weight(mu)
        return zero + 1.0 - fc, zero + fc
    if kind == LUT_KIND_FGD:
        return zero + lut_fresnel(mu, eta, kappa), zero
    if kind == LUT_KIND_DIELECTRIC:
        f = fresnel_dielectric(mu, eta)
        return zero + f, zero + 1.0 - f
    if kind == LUT_KIND_TIR:
        escapes = ~(eta < 1.0) | (mu > lut_critical_cos(eta))
        return zero + np.where(escapes, 1.0, 0.0), zero
    raise ValueError(f"unknown LUT kind {kind}")


def lut_exit_incident_cosine(mu, eta):
    """The incident cosine of a dielectric_rt cell: μ for η ≥ 1; for η < 1 μ is the cosine
    of the transmitted direction, so (Snell) the light meets the interface at
    sqrt(1 − η² (1 − μ²)), the critical cosine at μ = 0."""
    mu, eta = np.asarray(mu, np.float64), np.asarray(eta, np.float64)
    return np.where(eta < 1.0, np.sqrt(np.maximum(1.0 - eta * eta * (1.0 - mu * mu), 0.0)), mu)


def lut_exit_smooth_limit(mu, eta):
    """(R, T) = (F, 1 − F) of a dielectric_rt cell at α = 0, F from the incident cosine c
    and g = η cos θt (r_s = (c − g)/(c + g), r_p = (η² c − g)/(η² c + g), Born & Wolf
    §1.5): g = η μ for η < 1, so the μ = 0 node is the limit μ → 0+ at the critical angle
    (F = 1); g = sqrt(η² − 1 + μ²) for η ≥ 1, F = 0 in the limit c = g = 0 (η = 1, μ = 0)."""
    mu, eta = np.broadcast_arrays(np.asarray(mu, np.float64), np.asarray(eta, np.float64))
    c = lut_exit_incident_cosine(mu, eta)
    g = np.where(eta < 1.0, eta * mu,
                 np.sqrt(np.maximum((eta - 1.0) * (eta + 1.0) + mu * mu, 0.0)))
    eta2c = eta * eta * c
    with np.errstate(divide="ignore", invalid="ignore"):
        r_s = np.where(c + g > 0.0, (c - g) / np.where(c + g > 0.0, c + g, 1.0), 0.0)
        r_p = np.where(eta2c + g > 0.0, (eta2c - g) / np.where(eta2c + g > 0.0, eta2c + g, 1.0),
                       0.0)
    f = np.clip(0.5 * (r_s * r_s + r_p * r_p), 0.0, 1.0)
    return f, 1.0 - f


def lut_cell_integral(kind, mu, alpha, eta, kappa, gl_x, gl_w):
    """(v0, v1) of one LUT cell per element of the broadcast (μ, α, η, κ) arrays, with the
    rule (gl_x, gl_w) on [0, 1] (lut_quadrature.lut_rule) in every piece.
    tir returns τ = 1 − L; τ = 1 exactly for η >= 1 (nothing to integrate)."""
    mu, alpha, eta, kappa = (a.ravel() for a in np.broadcast_arrays(
        *(np.asarray(v, np.float64) for v in (mu, alpha, eta, kappa))))
    gl_x, gl_w = np.asarray(gl_x, np.float64), np.asarray(gl_w, np.float64)
    v0, v1 = np.zeros(mu.size), np.zeros(mu.size)
    chunk = max(1, 4096 // max(1, gl_x.size))
    for lo in range(0, mu.size, chunk):
        sl = slice(lo, lo + chunk)
        v0[sl], v1[sl] = _cells(kind, mu[sl], alpha[sl], eta[sl], kappa[sl], gl_x, gl_w)
    return v0, v1


def _cell_nodes(kind, mu, alpha, eta, kappa, gl_x, gl_w):
    """wi (M, 1, 1, 1, 3), normals h (M, P, Q, n, 3) and weights (M, P, Q, n) of every node
    of M cells: quarters × azimuth pieces × φ nodes (P), radial pieces (Q) × t nodes (n)."""
    wi = lut_incident(mu)                                                  # (M, 3)
    s = wi[:, 0]
    ue = lut_azimuth_breaks(kind, mu, eta, kappa)                          # (M, P_BREAKS + 2)
    lo_u, span_u = ue[:, None, :-1, None], np.diff(ue, axis=-1)[:, None, :, None]
    u = lo_u + span_u * gl_x
    quarter = np.arange(2)[None, :, None, None]
    cphi, sphi, dphi = lut_azimuth_node(u, quarter)
    wphi = span_u * gl_w * dphi
    shape = (mu.size, -1)
    cphi, sphi, wphi = (np.broadcast_to(v, np.broadcast(cphi, wphi).shape).reshape(shape)
                        for v in (cphi, sphi, wphi))
    col = (lambda v: v[:, None])                                                # noqa: E731
    te = lut_radial_breaks(kind, col(mu), col(alpha), col(eta), col(kappa), s[:, None] * cphi,
                           sphi)                                           # (M, P, Q + 1)
    lo_t, span_t = te[..., :-1, None], np.diff(te, axis=-1)[..., None]
    spsi, cpsi, dpsi = lut_radial_node(lo_t + span_t * gl_x)               # (M, P, Q, n)
    ex = (lambda v: v[:, None, None, None])                                     # noqa: E731
    cp4, sp4 = cphi[:, :, None, None], sphi[:, :, None, None]
    h = lut_half_vector(ex(alpha), spsi, cpsi, cp4, sp4)
    w = (wphi[:, :, None, None] * span_t * gl_w * dpsi
         * lut_geometric_weight(ex(mu), ex(alpha), spsi, cpsi, cp4))
    return wi[:, None, None, None, :], h, w


def _cells(kind, mu, alpha, eta, kappa, gl_x, gl_w):
    rt = kind == LUT_KIND_DIELECTRIC_RT
    # a dielectric_rt cell is a dielectric one at its incident cosine: the same breaks
    mu_i = lut_exit_incident_cosine(mu, eta) if rt else mu
    wi, h, w = _cell_nodes(LUT_KIND_DIELECTRIC if rt else kind, mu_i, alpha, eta, kappa,
                           gl_x, gl_w)
    ex = (lambda v: v[:, None, None, None])                                     # noqa: E731
    g0, g1 = lut_integrand(kind, wi, h, ex(alpha), ex(eta), ex(kappa))
    v0 = np.sum((w * g0).reshape(mu.size, -1), axis=-1)
    v1 = np.sum((w * g1).reshape(mu.size, -1), axis=-1)
    if kind == LUT_KIND_TIR:
        v0 = np.where(eta < 1.0, 1.0 - v0, 1.0)
    lim0, lim1 = lut_exit_smooth_limit(mu, eta) if rt else \
        lut_smooth_limit(kind, mu, eta, kappa)
    smooth = ~(alpha > 0.0)
    return np.where(smooth, lim0, v0), np.where(smooth, lim1, v1)


#: number of Legendre moments / nodes of the FGD rule in c (read from kernels/lut_integrands.h)
LUT_FGD_MOMENTS = header_defines("lut_integrands.h")["LUT_FGD_MOMENTS"]


def lut_fgd_c_rule():
    """(c_x, c_w): the LUT_FGD_MOMENTS-point Gauss–Legendre rule on [0, 1] in c."""
    x, w = np.polynomial.legendre.leggauss(LUT_FGD_MOMENTS)
    return 0.5 * (x + 1.0), 0.5 * w


def lut_legendre_accumulate(x, w):
    """Σ w P_k(x) over the trailing node axes for k < LUT_FGD_MOMENTS: (..., K)."""
    vander = np.polynomial.legendre.legvander(np.asarray(x, np.float64), LUT_FGD_MOMENTS - 1)
    return np.sum(np.asarray(w, np.float64)[..., None] * vander, axis=-2)


def lut_cell_moments(mu, alpha, gl_x, gl_w):
    """(M, K) Legendre moments m_k = ∫ P_k(2c − 1) dW_{μ,α}(c) of the F = 1 albedo measure
    (lut_integrands.h lut_cell_moments); the unit mass at c = μ for α = 0."""
    mu, alpha = (a.ravel() for a in np.broadcast_arrays(np.asarray(mu, np.float64),
                                                         np.asarray(alpha, np.float64)))
    gl_x, gl_w = np.asarray(gl_x, np.float64), np.asarray(gl_w, np.float64)
    out = np.zeros((mu.size, LUT_FGD_MOMENTS))
    chunk = max(1, 4096 // max(1, gl_x.size))
    for lo in range(0, mu.size, chunk):
        sl = slice(lo, lo + chunk)
        m, a = mu[sl], alpha[sl]
        one, zero = np.ones(m.size), np.zeros(m.size)
        wi, h, w = _cell_nodes(LUT_KIND_ALBEDO, m, a, one, zero, gl_x, gl_w)
        ex = (lambda v: v[:, None, None, None])                                 # noqa: E731
        g, _ = lut_integrand(LUT_KIND_ALBEDO, wi, h, ex(a), 1.0, 0.0)
        x = (2.0 * dot(wi, h) - 1.0).reshape(m.size, -1)
        mom = lut_legendre_accumulate(x, (w * g).reshape(m.size, -1))
        smooth = lut_legendre_accumulate((2.0 * m - 1.0)[:, None], np.ones((m.size, 1)))
        out[sl] = np.where((a > 0.0)[:, None], mom, smooth)
    return out


def lut_fgd_weights(m, c_x, c_w):
    """ω_j = w_j Σ_k (2k + 1) P_k(2c_j − 1) m_k: (M, K) weights of the rule in c."""
    vander = np.polynomial.legendre.legvander(2.0 * np.asarray(c_x) - 1.0, LUT_FGD_MOMENTS - 1)
    scale = 2.0 * np.arange(LUT_FGD_MOMENTS) + 1.0
    return ((np.asarray(m) * scale) @ vander.T) * np.asarray(c_w)


def lut_fgd_from_weights(omega, c_x, eta, kappa):
    """Σ_j ω_j F(c_j; η, κ) for weights omega (..., K) and broadcast η, κ (...)."""
    eta, kappa = np.asarray(eta, np.float64), np.asarray(kappa, np.float64)
    f = lut_fresnel(np.asarray(c_x), eta[..., None], kappa[..., None])
    return np.sum(np.asarray(omega) * f, axis=-1)
