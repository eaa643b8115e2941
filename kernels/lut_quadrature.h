/* lut_quadrature.h -- the deterministic quadrature behind every LUT: a product
 * Gauss-Legendre rule over microfacet normals, split at the kinks of the integrands.
 *
 * Why this rule (docs/luts.md §2): every LUT value is an integral over the normals h of an
 * isotropic GGX lobe, for the incident direction wi = (sqrt(1 − μ²), 0, μ).  Sampling it
 * (Monte Carlo or low-discrepancy points through the VNDF sampler) meets integrands that
 * are discontinuous or kinked where the reflected/refracted direction crosses the horizon
 * and where Fresnel hits the critical angle, which caps the convergence at O(N^-1..-1/2).
 * Instead:
 *   - ψ = atan(tan θh / α) flattens the measure D(h) cos θh dωh (its CDF is sin²ψ;
 *     Walter et al. 2007 eq. 35 inverted), so nodes sit where D has its mass for any α;
 *   - angles enter through half-angle tangents, t = tan(ψ/2) and u = tan(φh/2) per quarter
 *     turn, so node positions need no trigonometry (PoCL's sin/cos/atan cost 15-30 ns,
 *     docs/platform.md §1);
 *   - φh ∈ [0, π] (the integrands are even in φh) and, along each φh, t are split at every
 *     kink, all of which have closed forms in T = tan θh along the ray
 *     (a = sin θi cos φh):  c = wi·h = (aT + μ)/sqrt(1 + T²),
 *     wr.z = (−μT² + 2aT + μ)/(1 + T²);  plus geometric grading toward the
 *     near-singular layers of grazing incidence and of small α;
 *   - inside a piece the host's rule (Gauss-Legendre composed with a smoothstep,
 *     brdfgen/reference/lut_quadrature.py lut_rule) is mapped linearly.
 * Between breakpoints the integrands are analytic, so the rule converges spectrally.
 * Twin: brdfgen/reference/lut_quadrature.py (same names; pointer outputs here are tuple
 * returns there).
 */
#ifndef BRDFGEN_LUT_QUADRATURE_H
#define BRDFGEN_LUT_QUADRATURE_H
#include "brdfgen_real.h"

/* integrand kinds (brdfgen/reference/lut_quadrature.py LUT_KIND_*) */
#define LUT_KIND_ALBEDO 0       /* E(μ, α), F = 1 */
#define LUT_KIND_DFG 1          /* (∫(1 − Fc) …, ∫Fc …), Fc = (1 − VoH)^5 */
#define LUT_KIND_FGD 2          /* ∫F(VoH; η, κ) … */
#define LUT_KIND_DIELECTRIC 3   /* (reflected, transmitted) albedo of a dielectric */
#define LUT_KIND_TIR 4          /* escaping fraction τ */
#define LUT_KIND_DIELECTRIC_RT 5 /* the dielectric's (R, T) with μ the transmitted cosine
                                   for η < 1 (the fgt LUT, lut_integrands.h) */

#define LUT_PHI_BREAKS 8        /* interior azimuth breakpoints per quarter turn */
#define LUT_PSI_BREAKS 13       /* interior radial breakpoints per ray */
#define LUT_GRADED 4            /* graded breaks μ q^k (and q^-k), k < LUT_GRADED */
#define LUT_GRADING R(5.0)      /* q */

/* wi = (sqrt(1 − μ²), 0, μ): the incident direction of a LUT cell (φi = 0). */
inline real3 lut_incident(real mu)
{
    return (real3)(safe_sqrt(R(1.0) - mu * mu), R(0.0), mu);
}

/* Cosine of the critical angle for relative IOR η < 1, sqrt(1 − η²); 0 for η >= 1. */
inline real lut_critical_cos(real eta)
{
    return eta < R(1.0) ? safe_sqrt(R(1.0) - eta * eta) : R(0.0);
}

/* t = tan(ψ/2) for tan θh = num/den (num, den >= 0; den = 0 is θh = 90°), tan ψ =
 * tan θh / α:  t = num / (α den + sqrt(α² den² + num²)); 0 when undefined. */
inline real lut_half_angle_tan(real num, real den, real alpha)
{
    real ad = alpha * den;
    real d = ad + sqrt(ad * ad + num * num);
    return d > R(0.0) ? num / d : R(0.0);
}

/* u = tan(φ/2) of the azimuth with |cos φ| = p (p clamped to [0, 1]). */
inline real lut_azimuth_tan(real p)
{
    p = clamp01(p);
    return sqrt((R(1.0) - p) / (R(1.0) + p));
}

/* t where the reflected direction reaches the horizon: root of −μT² + 2aT + μ = 0,
 * T = (a + B)/μ = μ/(B − a), B = sqrt(a² + μ²), in the form that does not cancel. */
inline real lut_reflection_horizon_t(real mu, real a, real alpha)
{
    real b = sqrt(a * a + mu * mu);
    return a >= R(0.0) ? lut_half_angle_tan(a + b, mu, alpha)
                       : lut_half_angle_tan(mu, b - a, alpha);
}

/* t where h turns away from wi (c = 0 at T = −μ/a); 1 (θh = 90°) when a >= 0. */
inline real lut_facing_t(real mu, real a, real alpha)
{
    return a >= R(0.0) ? R(1.0) : lut_half_angle_tan(mu, -a, alpha);
}

/* t where the reflected direction has wr.z = z > 0, root of (μ + z)T² − 2aT − (μ − z) = 0:
 * T = (a + sqrt(a² + μ² − z²))/(μ + z); 0 if none.  At grazing incidence G2/μ falls from
 * 2/si to 0 within wr.z ≲ μ, a layer next to the horizon that the breaks z = μ q^k grade. */
inline real lut_grazing_layer_t(real mu, real a, real alpha, real z)
{
    real disc = a * a + mu * mu - z * z;
    real num = a + safe_sqrt(disc);
    return (disc >= R(0.0) && num > R(0.0)) ? lut_half_angle_tan(num, mu + z, alpha) : R(0.0);
}

/* T = num/den as t if it is >= 0 (num, den of any sign), else 0. */
inline real lut_root_t(real num, real den, real alpha)
{
    int good = (num >= R(0.0) && den > R(0.0)) || (num <= R(0.0) && den < R(0.0));
    return good ? lut_half_angle_tan(fabs(num), fabs(den), alpha) : R(0.0);
}

/* Where c = wi·h equals the critical cosine cc: the roots of
 * (a² − cc²) T² + 2aμ T + (μ² − cc²) = 0 in Numerical Recipes' stable form (§5.6);
 * 0 for a missing or negative root (a spurious root of the squared equation only adds a
 * piece, it never removes accuracy). */
inline void lut_tir_t(real mu, real a, real alpha, real cos_crit, real *t1, real *t2)
{
    real cc2 = cos_crit * cos_crit;
    real qa = a * a - cc2, qb = a * mu, qc = mu * mu - cc2;
    real disc = cc2 * (a * a + mu * mu - cc2);
    real sq = safe_sqrt(disc);
    real q = -(qb + (qb >= R(0.0) ? sq : -sq));
    int ok = disc >= R(0.0) && q != R(0.0);
    *t1 = ok ? lut_root_t(q, qa, alpha) : R(0.0);
    *t2 = ok ? lut_root_t(qc, q, alpha) : R(0.0);
}

/* Where the refracted direction is horizontal (η < 1 only): h ∝ wi + η wt with wt in the
 * horizon puts μT (cos φ, sin φ) on the circle of radius η about (sin θi, 0), so
 * μT = a ± sqrt(η² − sin²θi sin²φ); 0 where missing. */
inline void lut_refraction_horizon_t(real mu, real a, real sin_phi, real alpha, real eta,
                                     real *t1, real *t2)
{
    real s2 = fmax(R(1.0) - mu * mu, R(0.0));
    real disc = eta * eta - s2 * sin_phi * sin_phi;
    real sq = safe_sqrt(disc);
    int ok = disc >= R(0.0) && eta < R(1.0);
    real rp = a + sq, rm = a - sq;
    *t1 = (ok && rp > R(0.0)) ? lut_half_angle_tan(rp, mu, alpha) : R(0.0);
    *t2 = (ok && rm > R(0.0)) ? lut_half_angle_tan(rm, mu, alpha) : R(0.0);
}

/* Whether the integrand has a total-internal-reflection kink (dielectric with η < 1). */
inline int lut_uses_tir(int kind, real eta, real kappa)
{
    int tir_kind = kind == LUT_KIND_FGD || kind == LUT_KIND_DIELECTRIC || kind == LUT_KIND_TIR;
    return tir_kind && eta < R(1.0) && !(kappa > R(0.0));
}

/* Ascending insertion sort of n values (n <= 16): deterministic and tiny. */
inline void lut_sort(real *b, int n)
{
    for (int i = 1; i < n; ++i) {
        real v = b[i];
        int j = i - 1;
        while (j >= 0 && b[j] > v) {
            b[j + 1] = b[j];
            --j;
        }
        b[j + 1] = v;
    }
}

/* The LUT_PHI_BREAKS + 2 sorted u-edges of the azimuth pieces of one quarter turn (the
 * same for φ ∈ [0, π/2] and its mirror), 0 and 1 included.  Breaks: |a| = μ q^k (the
 * horizon cut changes scale within |a| ≲ μ at grazing incidence); with TIR: the azimuth
 * beyond which the circle c = cc no longer meets the ray (a² + μ² = cc²), the one beyond
 * which the refraction horizon does (sin θi sin φ = η, dielectric kind), a = cc (the far
 * end of the ray, h at 90° where c → a, crosses the critical cosine), and the azimuth
 * where the TIR line meets the reflection horizon (wr horizontal with wi·wr = 2cc² − 1,
 * since c² = (1 + wi·wr)/2). */
inline void lut_azimuth_breaks(int kind, real mu, real eta, real kappa, real *edges)
{
    real s = safe_sqrt(R(1.0) - mu * mu);
    real inv_s = R(1.0) / fmax(s, REAL_MIN_POS);
    real cc = lut_critical_cos(eta);
    int tir = lut_uses_tir(kind, eta, kappa);
    real *b = edges + 1;
    real g = mu * inv_s;
    for (int k = 0; k < LUT_GRADED; ++k) {
        b[k] = lut_azimuth_tan(g);
        g *= LUT_GRADING;
    }
    b[LUT_GRADED] = tir ? lut_azimuth_tan(safe_sqrt(cc * cc - mu * mu) * inv_s) : R(0.0);
    real ratio = fmin(eta * inv_s, R(1.0));
    b[LUT_GRADED + 1] = (tir && kind == LUT_KIND_DIELECTRIC)
                        ? lut_azimuth_tan(safe_sqrt(R(1.0) - ratio * ratio)) : R(0.0);
    b[LUT_GRADED + 2] = tir ? lut_azimuth_tan(cc * inv_s) : R(0.0);
    real cos_b = (R(2.0) * cc * cc - R(1.0)) * inv_s;
    int meets = tir && kind != LUT_KIND_TIR && fabs(cos_b) <= R(1.0);
    real p5 = fabs(s + cos_b) * rsqrt(fmax(s * s + R(2.0) * s * cos_b + R(1.0), REAL_MIN_POS));
    b[LUT_GRADED + 3] = meets ? lut_azimuth_tan(p5) : R(0.0);
    lut_sort(b, LUT_PHI_BREAKS);
    edges[0] = R(0.0);
    edges[LUT_PHI_BREAKS + 1] = R(1.0);
}

/* The LUT_PSI_BREAKS + 2 sorted t-edges along the ray of azimuth φ (a = sin θi cos φ):
 * 0, the interior breaks clamped to the end, and the end -- the reflection horizon for
 * reflection-only kinds, the facing limit c = 0 for the dielectric and TIR kinds.
 * Interior breaks: wr.z = μ q^k (grazing layer; not for TIR), T = q^-k where q^-k > α
 * (c has complex singularities at distance ~α from ψ = π/2, tan ψ = ±i/α), the reflection
 * horizon (dielectric kind: a kink of its reflected part), the TIR roots, the refraction
 * horizon (dielectric kind). */
inline void lut_radial_breaks(int kind, real mu, real alpha, real eta, real kappa, real a,
                              real sin_phi, real *edges)
{
    real t_refl = lut_reflection_horizon_t(mu, a, alpha);
    int full = kind == LUT_KIND_DIELECTRIC || kind == LUT_KIND_TIR;
    real end = full ? lut_facing_t(mu, a, alpha) : t_refl;
    int tir = lut_uses_tir(kind, eta, kappa);
    real *b = edges + 1;
    real z = mu, q = R(1.0);
    for (int k = 0; k < LUT_GRADED; ++k) {
        b[k] = kind != LUT_KIND_TIR ? lut_grazing_layer_t(mu, a, alpha, z) : R(0.0);
        b[LUT_GRADED + k] = R(1.0) / q > alpha ? lut_half_angle_tan(R(1.0), q, alpha) : R(0.0);
        z *= LUT_GRADING;
        q *= LUT_GRADING;
    }
    real t1 = R(0.0), t2 = R(0.0), r1 = R(0.0), r2 = R(0.0);
    if (tir) lut_tir_t(mu, a, alpha, lut_critical_cos(eta), &t1, &t2);
    if (tir && kind == LUT_KIND_DIELECTRIC) lut_refraction_horizon_t(mu, a, sin_phi, alpha, eta,
                                                                     &r1, &r2);
    b[2 * LUT_GRADED] = kind == LUT_KIND_DIELECTRIC ? t_refl : R(0.0);
    b[2 * LUT_GRADED + 1] = t1;
    b[2 * LUT_GRADED + 2] = t2;
    b[2 * LUT_GRADED + 3] = r1;
    b[2 * LUT_GRADED + 4] = r2;
    for (int k = 0; k < LUT_PSI_BREAKS; ++k) b[k] = fmin(b[k], end);
    lut_sort(b, LUT_PSI_BREAKS);
    edges[0] = R(0.0);
    edges[LUT_PSI_BREAKS + 1] = end;
}

/* (cos φ, sin φ) at u = tan(φ/2) on the first quarter turn (quarter 0) or at the mirrored
 * azimuth π − φ (quarter 1); returns dφ/du = 2/(1 + u²). */
inline real lut_azimuth_node(real u, int quarter, real *cos_phi, real *sin_phi)
{
    real inv = R(1.0) / (R(1.0) + u * u);
    real c = (R(1.0) - u * u) * inv;
    *cos_phi = quarter == 0 ? c : -c;
    *sin_phi = R(2.0) * u * inv;
    return R(2.0) * inv;
}

/* (sin ψ, cos ψ) at t = tan(ψ/2); returns dψ/dt = 2/(1 + t²). */
inline real lut_radial_node(real t, real *sin_psi, real *cos_psi)
{
    real inv = R(1.0) / (R(1.0) + t * t);
    *sin_psi = R(2.0) * t * inv;
    *cos_psi = (R(1.0) - t * t) * inv;
    return R(2.0) * inv;
}

/* Unit microfacet normal with tan θh = α tan ψ at azimuth φ:
 * (α sinψ cosφ, α sinψ sinφ, cosψ) / sqrt(α² sin²ψ + cos²ψ); (0, 0, 0) if degenerate. */
inline real3 lut_half_vector(real alpha, real sin_psi, real cos_psi, real cos_phi, real sin_phi)
{
    real as = alpha * sin_psi;
    real n2 = as * as + cos_psi * cos_psi;
    real inv = n2 > R(0.0) ? rsqrt(n2) : R(0.0);
    return (real3)(as * cos_phi * inv, as * sin_phi * inv, cos_psi * inv);
}

/* (1/π) sin 2ψ · (wi·h)/cos θh = (2/π) sinψ (sin θi α sinψ cos φ + μ cosψ): the measure
 * D(h) cos θh dωh = sin 2ψ dψ dφ/(2π) (doubled for φ ∈ [π, 2π]) times the factor
 * (wi·h)/cos θh that, with dωo = 4 |wi·h| dωh (Walter et al. 2007 eq. 14), turns the
 * albedo ∫ f cos θo dωo into an integral over h; written without dividing by cos θh. */
inline real lut_geometric_weight(real mu, real alpha, real sin_psi, real cos_psi, real cos_phi)
{
    real s = safe_sqrt(R(1.0) - mu * mu);
    return R(2.0) * BRDFGEN_INV_PI * sin_psi * (s * alpha * sin_psi * cos_phi + mu * cos_psi);
}

#endif
