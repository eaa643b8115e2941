/* fresnel.h -- exact unpolarised Fresnel reflectance (docs/design.md §1: no Schlick in the model).
 *
 * Twin: brdfgen/reference/fresnel.py.  Both functions take the cosine between the incident
 * direction and the (micro)normal and the relative IOR eta = η_t / η_i of the far side.
 */
#ifndef BRDFGEN_FRESNEL_H
#define BRDFGEN_FRESNEL_H
#include "brdfgen_real.h"

/* Dielectric Fresnel reflectance, unpolarised (mean of s and p, Born & Wolf §1.5).
 * cos_theta_i < 0 means the incident light is on the far side: eta is inverted.
 * Returns 1 under total internal reflection.  Written with g = η cos θt =
 * sqrt(η² − 1 + cos²θi) and the factored amplitudes
 *     r_s = (1 − η²) / (c + g)²,   r_p = (η² − 1)(c² (η² + 1) − 1) / (η² c + g)²
 * (equal to the textbook (c − g)/(c + g) and (η² c − g)/(η² c + g)) so that η → 1, where
 * the reflectance is O((η − 1)²), keeps its relative precision in float32. */
BRDFGEN_INLINE real fresnel_dielectric(real cos_theta_i, real eta)
{
    /* branch-free (selects, vsqrt) for the per-pair loops */
    int flip = cos_theta_i < R(0.0);
    eta = flip ? R(1.0) / eta : eta;
    real c = vfmin(vfabs(cos_theta_i), R(1.0));
    real eta2_m1 = (eta - R(1.0)) * (eta + R(1.0));
    real g2 = eta2_m1 + c * c;
    int tir = !(g2 > R(0.0));
    real g = vsqrt(tir ? R(1.0) : g2);
    real eta2 = eta * eta;
    real r_s = -eta2_m1 / sqr(c + g);
    real den_p = sqr(eta2 * c + g);
    int p_ok = den_p > R(0.0);
    real r_p = eta2_m1 * (c * c * (eta2 + R(1.0)) - R(1.0)) / (p_ok ? den_p : R(1.0));
    r_p = p_ok ? r_p : R(1.0);
    real r = clamp01(R(0.5) * (r_s * r_s + r_p * r_p));
    return tir ? R(1.0) : r;
}

/* Conductor Fresnel reflectance for the complex relative IOR eta + i k, unpolarised.
 * With a + i b = sqrt(η̃² − sin²θ) (so a² − b² = t0 = η² − k² − sin²θ and a b = η k):
 *     Rs = ((a − cos)² + b²) / ((a + cos)² + b²)
 *     Rp = Rs ((a cos − sin²)² + b² cos²) / ((a cos + sin²)² + b² cos²)
 * (Born & Wolf §14.2; the same quantities as pbrt-v3's FrConductor, but written as sums of
 * squares so nothing cancels: a² or b² is taken from whichever of (|t0| ± t0)/2 does not
 * cancel and the other from a b = η k).  With k = 0 it equals fresnel_dielectric for
 * cos_theta_i >= 0, TIR included.  cos_theta_i is clamped to [0, 1]. */
BRDFGEN_INLINE real fresnel_conductor(real cos_theta_i, real eta, real k)
{
    real c = clamp01(cos_theta_i);
    real c2 = c * c;
    real s2 = R(1.0) - c2;
    real t0 = eta * eta - k * k - s2;
    real eta_k = eta * k;
    /* hypot(t0, 2 η k) without the call (PoCL's hypot keeps the loop scalar); callers keep
     * η, k below 1e9 in float32 (brdfgen/precision.py), so the squares do not overflow */
    real a2_plus_b2 = vsqrt(t0 * t0 + R(4.0) * eta_k * eta_k);
    /* the root of whichever of (|t0| ± t0)/2 does not cancel, the other from a b = η k */
    real p = vsqrt(R(0.5) * (a2_plus_b2 + vfabs(t0)));
    real q = eta_k / (p > R(0.0) ? p : R(1.0));
    q = p > R(0.0) ? q : R(0.0);
    int pos = t0 >= R(0.0);
    real a = pos ? p : q, b = pos ? q : p;
    real b2 = b * b;
    real rs_num = sqr(a - c) + b2, rs_den = sqr(a + c) + b2;
    real rp_num = sqr(a * c - s2) + b2 * c2, rp_den = sqr(a * c + s2) + b2 * c2;
    /* A zero denominator needs c = 0 and a = b = 0 (no medium at all): reflect fully.
     * (R_s + R_p)/2 = R_s (1 + rp_num / rp_den)/2 over one division. */
    real den = rs_den * rp_den;
    int ok = den > R(0.0);
    real r = R(0.5) * rs_num * (rp_den + rp_num) / (ok ? den : R(1.0));
    return ok ? clamp01(r) : R(1.0);
}

#endif
