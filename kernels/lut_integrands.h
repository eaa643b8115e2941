/* lut_integrands.h -- what each LUT integrates, and the integral of one LUT cell.
 *
 * For the incident direction wi = (sqrt(1 − μ²), 0, μ), a microfacet normal h with
 * c = wi·h, the reflected wr = 2c h − wi and the refracted wt, every LUT value is the
 * directional albedo ∫ f cos θo dωo rewritten over normals (dωo = 4c dωh):
 *
 *     ∫ D(h) cos θh · c/(μ cos θh) · g(h) dωh
 *
 *   kind        g(h)                                        where
 *   albedo      G2(wi, wr)                                  wr.z > 0
 *   dfg         (1 − Fc) G2(wi, wr),  Fc G2(wi, wr)         Fc = (1 − c)^5
 *   fgd         F(c; η, κ) G2(wi, wr)                       exact Fresnel
 *   dielectric  F(c; η) G2(wi, wr),  (1 − F) G2(wi, wt)     wt.z < 0, no TIR
 *   tir (L)     G1(wi)                                      0 < c < cos θc, τ = 1 − L
 *   dielectric_rt  as dielectric; for η < 1 the cell's μ is the transmitted cosine
 *
 * G2 is the height-correlated Smith term of docs/design.md §1; the tir integrand with G1 is the
 * visible-normal density D_wi(h) = G1 c D/μ (Heitz 2014 eq. 2), so L is the share of the
 * visible normals that meet the light beyond the critical angle.  The factor G/μ is
 * written in closed form so μ = 0 is a regular point.
 * Twin: brdfgen/reference/lut_integrands.py.
 */
#ifndef BRDFGEN_LUT_INTEGRANDS_H
#define BRDFGEN_LUT_INTEGRANDS_H
#include "brdfgen_real.h"
#include "frame.h"
#include "fresnel.h"
#include "microfacet_ggx.h"
#include "lut_quadrature.h"

/* Height-correlated G2(wi, wo) / |cos θi| = 2|zo| / (|zo| si + |zi| so),
 * s = sqrt(z² + α²(x² + y²)): finite at zi = 0; 0 when both are grazing. */
inline real smith_g2_over_cos_i(real3 wi, real3 wo, real alpha)
{
    real zi = fabs(wi.z), zo = fabs(wo.z);
    real si = sqrt(zi * zi + ggx_projected_q(wi, alpha, alpha));
    real so = sqrt(zo * zo + ggx_projected_q(wo, alpha, alpha));
    real den = zo * si + zi * so;
    return den > R(0.0) ? R(2.0) * zo / den : R(0.0);
}

/* G1(wi) / |cos θi| = 2 / (|zi| + si); 0 if wi is grazing on a smooth surface. */
inline real smith_g1_over_cos_i(real3 wi, real alpha)
{
    real zi = fabs(wi.z);
    real den = zi + sqrt(zi * zi + ggx_projected_q(wi, alpha, alpha));
    return den > R(0.0) ? R(2.0) / den : R(0.0);
}

/* G2(wi, −wi) / |cos θi| = 1 / si: an index-matched interface (η = 1) transmits along
 * −wi, where 2|zo| / (|zo| si + |zi| so) is 1/si for every zi > 0; written so, its limit
 * zi → 0+ (1/α) is also its value at grazing incidence.  0 if si = 0. */
inline real lut_matched_g2_over_cos_i(real3 wi, real alpha)
{
    real zi = fabs(wi.z);
    real si = sqrt(zi * zi + ggx_projected_q(wi, alpha, alpha));
    return si > R(0.0) ? R(1.0) / si : R(0.0);
}

/* Fc = (1 − c)^5, c = VoH clamped to [0, 1]: Schlick 1994 as Karis 2013 and Filament use
 * it in their DFG LUTs (F = F0 (1 − Fc) + F90 Fc); multiplied out, no pow. */
inline real schlick_weight(real c)
{
    real m = R(1.0) - clamp01(c);
    real m2 = m * m;
    return m2 * m2 * m;
}

/* Exact Fresnel of the FGD LUT: conductor for κ > 0, dielectric (TIR included) for
 * κ = 0 -- the choice microfacet_reflection_brdf makes. */
inline real lut_fresnel(real c, real eta, real kappa)
{
    return kappa > R(0.0) ? fresnel_conductor(c, eta, kappa) : fresnel_dielectric(c, eta);
}

/* (g0, g1) of the table above at the normal h. */
inline real2 lut_integrand(int kind, real3 wi, real3 h, real alpha, real eta, real kappa)
{
    real c = dot(wi, h);
    real3 wr = R(2.0) * c * h - wi;
    real g_r = wr.z > R(0.0) ? smith_g2_over_cos_i(wi, wr, alpha) : R(0.0);
    if (kind == LUT_KIND_ALBEDO) return (real2)(g_r, R(0.0));
    if (kind == LUT_KIND_DFG) {
        real fc = schlick_weight(c);
        return (real2)((R(1.0) - fc) * g_r, fc * g_r);
    }
    if (kind == LUT_KIND_FGD) return (real2)(lut_fresnel(c, eta, kappa) * g_r, R(0.0));
    if (kind == LUT_KIND_DIELECTRIC_RT && eta == R(1.0))
        /* no interface: F = 0, wt = −wi (the limit μ → 0+ at grazing incidence) */
        return (real2)(R(0.0), c > R(0.0) ? lut_matched_g2_over_cos_i(wi, alpha) : R(0.0));
    if (kind == LUT_KIND_DIELECTRIC || kind == LUT_KIND_DIELECTRIC_RT) {
        real f = fresnel_dielectric(fmax(c, R(0.0)), eta);
        real3 wt;
        real g_t = R(0.0);
        if (c > R(0.0) && refract(wi, h, eta, &wt) && wt.z < R(0.0))
            g_t = smith_g2_over_cos_i(wi, wt, alpha);
        return (real2)(f * g_r, (R(1.0) - f) * g_t);
    }
    /* LUT_KIND_TIR */
    real cc = lut_critical_cos(eta);
    return (real2)((c > R(0.0) && c < cc) ? smith_g1_over_cos_i(wi, alpha) : R(0.0), R(0.0));
}

/* (v0, v1) at α = 0: the lobe is the mirror direction, G2 = 1 and c = μ. */
inline real2 lut_smooth_limit(int kind, real mu, real eta, real kappa)
{
    if (kind == LUT_KIND_ALBEDO) return (real2)(R(1.0), R(0.0));
    if (kind == LUT_KIND_DFG) {
        real fc = schlick_weight(mu);
        return (real2)(R(1.0) - fc, fc);
    }
    if (kind == LUT_KIND_FGD) return (real2)(lut_fresnel(mu, eta, kappa), R(0.0));
    if (kind == LUT_KIND_DIELECTRIC) {
        real f = fresnel_dielectric(mu, eta);
        return (real2)(f, R(1.0) - f);
    }
    /* TIR: the mirror direction escapes iff it is inside the cone; always for η >= 1 */
    return (real2)((!(eta < R(1.0)) || mu > lut_critical_cos(eta)) ? R(1.0) : R(0.0), R(0.0));
}

/* The incident cosine of a dielectric_rt cell: μ for η >= 1; for η < 1 μ is the cosine
 * of the transmitted direction (docs/luts.md, fgt), so by Snell's law the light meets the
 * interface at sqrt(1 − η² (1 − μ²)): the critical cosine at μ = 0. */
inline real lut_exit_incident_cosine(real mu, real eta)
{
    return eta < R(1.0) ? safe_sqrt(R(1.0) - eta * eta * (R(1.0) - mu * mu)) : mu;
}

/* (R, T) = (F, 1 − F) of a dielectric_rt cell at α = 0, Fresnel from the incident cosine
 * c and g = η cos θt: r_s = (c − g)/(c + g), r_p = (η² c − g)/(η² c + g) (Born & Wolf
 * §1.5).  For η < 1 g = η μ exactly (μ is the transmitted cosine), so the μ = 0 node is
 * the limit μ → 0+ at the critical angle, F = 1, instead of a Fresnel evaluated at a
 * rounded critical cosine (where 1 − F grows as the square root of the rounding); for
 * η >= 1 g = sqrt(η² − 1 + μ²), and at η = 1, μ = 0 (c = g = 0) the limit F = 0. */
inline real2 lut_exit_smooth_limit(real mu, real eta)
{
    real c = lut_exit_incident_cosine(mu, eta);
    real g = eta < R(1.0) ? eta * mu : sqrt((eta - R(1.0)) * (eta + R(1.0)) + mu * mu);
    real eta2c = eta * eta * c;
    real r_s = c + g > R(0.0) ? (c - g) / (c + g) : R(0.0);
    real r_p = eta2c + g > R(0.0) ? (eta2c - g) / (eta2c + g) : R(0.0);
    real f = clamp01(R(0.5) * (r_s * r_s + r_p * r_p));
    return (real2)(f, R(1.0) - f);
}

/* (v0, v1) of one LUT cell: the piecewise product rule of lut_quadrature.h with the host's
 * rule (gl_x, gl_w; `order` nodes on [0, 1], lut_rule) in every piece.  tir returns
 * τ = 1 − L, exactly 1 for η >= 1 (no critical angle).  Sums run in a fixed order, so a
 * cell is bit-identical from run to run on one device. */
inline real2 lut_cell_integral(int kind, real mu, real alpha, real eta, real kappa,
                               __global const real *gl_x, __global const real *gl_w, int order)
{
    if (kind == LUT_KIND_TIR && !(eta < R(1.0))) return (real2)(R(1.0), R(0.0));
    int rt = kind == LUT_KIND_DIELECTRIC_RT;
    if (!(alpha > R(0.0)))
        return rt ? lut_exit_smooth_limit(mu, eta) : lut_smooth_limit(kind, mu, eta, kappa);
    /* a dielectric_rt cell is a dielectric one at its incident cosine: the same breaks */
    int shape = rt ? LUT_KIND_DIELECTRIC : kind;
    if (rt) mu = lut_exit_incident_cosine(mu, eta);
    real3 wi = lut_incident(mu);
    real s = wi.x;
    real ue[LUT_PHI_BREAKS + 2];
    real te[LUT_PSI_BREAKS + 2];
    lut_azimuth_breaks(shape, mu, eta, kappa, ue);
    real v0 = R(0.0), v1 = R(0.0);
    for (int quarter = 0; quarter < 2; ++quarter) {
        for (int p = 0; p <= LUT_PHI_BREAKS; ++p) {
            real u_lo = ue[p], u_span = ue[p + 1] - ue[p];
            if (!(u_span > R(0.0))) continue;
            for (int j = 0; j < order; ++j) {
                real cphi, sphi;
                real dphi = lut_azimuth_node(u_lo + u_span * gl_x[j], quarter, &cphi, &sphi);
                real w_phi = u_span * gl_w[j] * dphi;
                lut_radial_breaks(shape, mu, alpha, eta, kappa, s * cphi, sphi, te);
                real acc0 = R(0.0), acc1 = R(0.0);
                for (int q = 0; q <= LUT_PSI_BREAKS; ++q) {
                    real t_lo = te[q], t_span = te[q + 1] - te[q];
                    if (!(t_span > R(0.0))) continue;
                    for (int k = 0; k < order; ++k) {
                        real spsi, cpsi;
                        real dpsi = lut_radial_node(t_lo + t_span * gl_x[k], &spsi, &cpsi);
                        real3 h = lut_half_vector(alpha, spsi, cpsi, cphi, sphi);
                        real w = t_span * gl_w[k] * dpsi
                                 * lut_geometric_weight(mu, alpha, spsi, cpsi, cphi);
                        real2 g = lut_integrand(kind, wi, h, alpha, eta, kappa);
                        acc0 += w * g.x;
                        acc1 += w * g.y;
                    }
                }
                v0 += w_phi * acc0;
                v1 += w_phi * acc1;
            }
        }
    }
    if (kind == LUT_KIND_TIR) v0 = R(1.0) - v0;
    return (real2)(v0, v1);
}

/* Moments of the FGD measure.  F depends on the normal only through c = wi·h, so
 * FGD(μ, α, η, κ) = ∫ F(c; η, κ) dW_{μ,α}(c) with the measure W of the albedo integrand.
 * Per (μ, α) the Legendre moments m_k = ∫ P_k(2c − 1) dW (k < LUT_FGD_MOMENTS) are
 * integrated once with the rule above and folded into weights ω_j at the K Gauss-Legendre
 * nodes c_j of [0, 1]:  ω_j = w_j Σ_k (2k + 1) P_k(x_j) m_k  (x_j = 2c_j − 1, Σ w_j = 1),
 * the interpolatory rule ∫ p dW for the degree-(K − 1) interpolant p of F at the c_j.  A
 * cell then costs K Fresnel evaluations instead of thousands; the error is F's Legendre
 * tail (1e-8 for K = 32 on every conductor and η >= 1 dielectric of the FGD grid).  The
 * dielectric with η < 1 has the TIR kink in c and is integrated directly. */
#define LUT_FGD_MOMENTS 32

/* Adds w P_k(x) to m[k] for k < LUT_FGD_MOMENTS (Bonnet's recurrence). */
inline void lut_legendre_accumulate(real x, real w, real *m)
{
    real p0 = R(1.0), p1 = x;
    m[0] += w;
    m[1] += w * x;
    for (int k = 1; k + 1 < LUT_FGD_MOMENTS; ++k) {
        real p2 = ((real)(2 * k + 1) * x * p1 - (real)k * p0) / (real)(k + 1);
        m[k + 1] += w * p2;
        p0 = p1;
        p1 = p2;
    }
}

/* m_k = ∫ P_k(2c − 1) dW_{μ,α}(c), W the measure of the F = 1 albedo integrand; at α = 0
 * W is the unit mass at c = μ. */
inline void lut_cell_moments(real mu, real alpha, __global const real *gl_x,
                             __global const real *gl_w, int order, real *m)
{
    for (int k = 0; k < LUT_FGD_MOMENTS; ++k) m[k] = R(0.0);
    if (!(alpha > R(0.0))) {
        lut_legendre_accumulate(R(2.0) * mu - R(1.0), R(1.0), m);
        return;
    }
    real3 wi = lut_incident(mu);
    real s = wi.x;
    real ue[LUT_PHI_BREAKS + 2];
    real te[LUT_PSI_BREAKS + 2];
    lut_azimuth_breaks(LUT_KIND_ALBEDO, mu, R(1.0), R(0.0), ue);
    for (int quarter = 0; quarter < 2; ++quarter) {
        for (int p = 0; p <= LUT_PHI_BREAKS; ++p) {
            real u_lo = ue[p], u_span = ue[p + 1] - ue[p];
            if (!(u_span > R(0.0))) continue;
            for (int j = 0; j < order; ++j) {
                real cphi, sphi;
                real dphi = lut_azimuth_node(u_lo + u_span * gl_x[j], quarter, &cphi, &sphi);
                real w_phi = u_span * gl_w[j] * dphi;
                lut_radial_breaks(LUT_KIND_ALBEDO, mu, alpha, R(1.0), R(0.0), s * cphi, sphi, te);
                for (int q = 0; q <= LUT_PSI_BREAKS; ++q) {
                    real t_lo = te[q], t_span = te[q + 1] - te[q];
                    if (!(t_span > R(0.0))) continue;
                    for (int k = 0; k < order; ++k) {
                        real spsi, cpsi;
                        real dpsi = lut_radial_node(t_lo + t_span * gl_x[k], &spsi, &cpsi);
                        real3 h = lut_half_vector(alpha, spsi, cpsi, cphi, sphi);
                        real w = w_phi * t_span * gl_w[k] * dpsi
                                 * lut_geometric_weight(mu, alpha, spsi, cpsi, cphi);
                        real g = lut_integrand(LUT_KIND_ALBEDO, wi, h, alpha, R(1.0), R(0.0)).x;
                        lut_legendre_accumulate(R(2.0) * dot(wi, h) - R(1.0), w * g, m);
                    }
                }
            }
        }
    }
}

/* ω_j = w_j Σ_k (2k + 1) P_k(x_j) m_k at the nodes x_j = 2c_j − 1 of the c rule
 * (c_w: its weights on [0, 1]); writes LUT_FGD_MOMENTS weights. */
inline void lut_fgd_weights(const real *m, __global const real *c_x, __global const real *c_w,
                            real *omega)
{
    for (int j = 0; j < LUT_FGD_MOMENTS; ++j) {
        real x = R(2.0) * c_x[j] - R(1.0);
        real p0 = R(1.0), p1 = x;
        real acc = m[0] + R(3.0) * x * m[1];
        for (int k = 1; k + 1 < LUT_FGD_MOMENTS; ++k) {
            real p2 = ((real)(2 * k + 1) * x * p1 - (real)k * p0) / (real)(k + 1);
            acc += (real)(2 * k + 3) * p2 * m[k + 1];
            p0 = p1;
            p1 = p2;
        }
        omega[j] = c_w[j] * acc;
    }
}

/* FGD of one (η, κ) from the weights of its (μ, α): Σ_j ω_j F(c_j; η, κ). */
inline real lut_fgd_from_weights(__global const real *omega, __global const real *c_x,
                                 real eta, real kappa)
{
    real acc = R(0.0);
    for (int j = 0; j < LUT_FGD_MOMENTS; ++j) acc += omega[j] * lut_fresnel(c_x[j], eta, kappa);
    return acc;
}

#endif
