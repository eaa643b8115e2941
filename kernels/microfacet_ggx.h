/* microfacet_ggx.h -- anisotropic GGX (Trowbridge-Reitz) microfacet distribution.
 *
 * All functions work in the frame of the layer that owns the roughness (alpha_x along its
 * tangent, alpha_y along its bitangent; see frame.h for rotating into it).  Conventions:
 * docs/design.md §1 -- D is normalised so that ∫ D(m) cos θm dm = 1, Smith masking with the
 * height-correlated G2 = 1 / (1 + Λ(wi) + Λ(wo)), visible normals sampled after Heitz 2018
 * ("Sampling the GGX Distribution of Visible Normals", JCGT 7(4)).
 * Twin: brdfgen/reference/microfacet_ggx.py (same names and argument order).
 *
 * Written without pow/pown/trig in D, Λ, G (PoCL's builtins cost 20-200 ns each and keep
 * loops scalar, docs/performance.md); D and G2/cos are branch-free (selects, vsqrt) for the
 * per-pair loops; the sampler needs one sincos.
 */
#ifndef BRDFGEN_MICROFACET_GGX_H
#define BRDFGEN_MICROFACET_GGX_H
#include "brdfgen_real.h"
#include "frame.h"

/* D(wm) = 1 / (π αx αy (x²/αx² + y²/αy² + z²)²) for a unit microfacet normal
 * wm = (x, y, z) with z > 0 (Walter et al. 2007 eq. 33 rewritten without tan θ and φ); 0 below the horizon.
 * Units: 1/sr. */
BRDFGEN_INLINE real ggx_d_xyz(real x, real y, real z, real alpha_x, real alpha_y)
{
    real t = sqr(x / alpha_x) + sqr(y / alpha_y) + sqr(z);
    real d = R(1.0) / (BRDFGEN_PI * alpha_x * alpha_y * t * t);
    return z > R(0.0) ? d : R(0.0);
}

/* ggx_d of a real3.  The per-pair kernels use the _xyz forms: PoCL widens a loop over
 * work items only when its body is scalar -- float3 arithmetic in it keeps it scalar
 * (docs/performance.md). */
BRDFGEN_INLINE real ggx_d(real3 wm, real alpha_x, real alpha_y)
{
    return ggx_d_xyz(wm.x, wm.y, wm.z, alpha_x, alpha_y);
}

/* q(w) = αx² x² + αy² y² = α(φ)² sin²θ: the projected roughness term shared by Λ and G. */
BRDFGEN_INLINE real ggx_projected_q(real3 w, real alpha_x, real alpha_y)
{
    return sqr(alpha_x * w.x) + sqr(alpha_y * w.y);
}

/* Smith Λ(w) = (−1 + sqrt(1 + α(φ)² tan²θ)) / 2 (Heitz 2014 eq. 72), written as
 * q / (2|z| (|z| + sqrt(z² + q))) to avoid cancellation when α tan θ is small.  Dimensionless,
 * ≥ 0; +inf at z = 0 (callers use ggx_g1 / smith_g2, which stay finite there). */
inline real ggx_lambda(real3 w, real alpha_x, real alpha_y)
{
    real z = fabs(w.z);
    real q = ggx_projected_q(w, alpha_x, alpha_y);
    return q / (R(2.0) * z * (z + sqrt(z * z + q)));
}

/* G1(w) = 1 / (1 + Λ(w)) = 2|z| / (|z| + sqrt(z² + q)).  In [0, 1]; 0 at grazing. */
inline real smith_g1(real3 w, real alpha_x, real alpha_y)
{
    real z = fabs(w.z);
    real s = sqrt(z * z + ggx_projected_q(w, alpha_x, alpha_y));
    real denom = z + s;
    return denom > R(0.0) ? R(2.0) * z / denom : R(0.0);
}

/* Height-correlated G2(wi, wo) = 1 / (1 + Λ(wi) + Λ(wo)) (Heitz 2014 eq. 99), multiplied
 * through by 2|zi||zo|: G2 = 2|zi||zo| / (|zo| si + |zi| so), s = sqrt(z² + q).
 * Finite everywhere; 0 when either direction is grazing. */
inline real smith_g2(real3 wi, real3 wo, real alpha_x, real alpha_y)
{
    real zi = fabs(wi.z), zo = fabs(wo.z);
    real si = sqrt(zi * zi + ggx_projected_q(wi, alpha_x, alpha_y));
    real so = sqrt(zo * zo + ggx_projected_q(wo, alpha_x, alpha_y));
    real denom = zo * si + zi * so;
    return denom > R(0.0) ? R(2.0) * zi * zo / denom : R(0.0);
}

/* G2(wi, wo) / (|cos θi| |cos θo|) = 2 / (|zo| si + |zi| so), wi = (xi, yi, zi) and
 * wo = (xo, yo, zo): the form every BRDF needs,
 * free of the 1/(cos θi cos θo) that underflows to 0 (and gives inf/NaN) when both
 * cosines are tiny.  0 when both directions are exactly grazing. */
BRDFGEN_INLINE real smith_g2_over_cos_xyz(real xi, real yi, real zi, real xo, real yo,
                                          real zo, real alpha_x, real alpha_y)
{
    zi = vfabs(zi);
    zo = vfabs(zo);
    real si = vsqrt(zi * zi + sqr(alpha_x * xi) + sqr(alpha_y * yi));
    real so = vsqrt(zo * zo + sqr(alpha_x * xo) + sqr(alpha_y * yo));
    real denom = zo * si + zi * so;
    int ok = denom > R(0.0);
    real g = R(2.0) / (ok ? denom : R(1.0));
    return ok ? g : R(0.0);
}

/* smith_g2_over_cos of two real3 (see ggx_d for why the _xyz form exists). */
BRDFGEN_INLINE real smith_g2_over_cos(real3 wi, real3 wo, real alpha_x, real alpha_y)
{
    return smith_g2_over_cos_xyz(wi.x, wi.y, wi.z, wo.x, wo.y, wo.z, alpha_x, alpha_y);
}

/* Distribution of visible normals D_w(wm) = G1(w) max(0, w·wm) D(wm) / cos θ_w
 * (Heitz 2014 eq. 2).  1/sr; 0 for w at or below the horizon. */
inline real ggx_vndf_pdf(real3 w, real3 wm, real alpha_x, real alpha_y)
{
    if (!(w.z > R(0.0))) return R(0.0);
    real w_dot_m = dot(w, wm);
    if (!(w_dot_m > R(0.0))) return R(0.0);
    return smith_g1(w, alpha_x, alpha_y) * w_dot_m * ggx_d(wm, alpha_x, alpha_y) / w.z;
}

/* Sample a visible normal for w (z > 0) from (u1, u2) in [0, 1)², Heitz 2018 listing 1:
 * stretch w to the hemisphere configuration, sample the projected disc with the half-disc
 * warp, unstretch.  The pdf of the result is ggx_vndf_pdf(w, wm, ...). */
inline real3 sample_ggx_vndf(real3 w, real alpha_x, real alpha_y, real u1, real u2)
{
    real3 vh = (real3)(alpha_x * w.x, alpha_y * w.y, w.z);
    vh = vh * rsqrt(dot(vh, vh));
    real len2 = vh.x * vh.x + vh.y * vh.y;
    real3 t1 = len2 > R(0.0) ? (real3)(-vh.y, vh.x, R(0.0)) * rsqrt(len2)
                             : (real3)(R(1.0), R(0.0), R(0.0));
    real3 t2 = cross(vh, t1);
    real r = sqrt(u1);
    real c;
    real s = sincos(R(2.0) * BRDFGEN_PI * u2, &c);
    real p1 = r * c;
    real p2 = r * s;
    real blend = R(0.5) * (R(1.0) + vh.z);
    p2 = (R(1.0) - blend) * safe_sqrt(R(1.0) - p1 * p1) + blend * p2;
    real3 nh = p1 * t1 + p2 * t2 + safe_sqrt(R(1.0) - p1 * p1 - p2 * p2) * vh;
    real3 ne = (real3)(alpha_x * nh.x, alpha_y * nh.y, fmax(R(0.0), nh.z));
    return ne * rsqrt(dot(ne, ne));
}

#endif
