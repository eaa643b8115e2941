/* microfacet_interface.h -- one rough interface as a BSDF: the microfacet reflection BRDF
 * (dielectric or conductor) and the dielectric transmission BTDF (Walter et al. 2007,
 * "Microfacet Models for Refraction through Rough Surfaces", eqs. 20-21).
 *
 * wi points toward the light, wo toward the viewer, both in the layer's own frame
 * (frame.h: to_layer_frame).  Values are f in 1/sr without the cosine (docs/design.md §1).
 * Twin: brdfgen/reference/microfacet_interface.py.
 */
#ifndef BRDFGEN_MICROFACET_INTERFACE_H
#define BRDFGEN_MICROFACET_INTERFACE_H
#include "brdfgen_real.h"
#include "frame.h"
#include "fresnel.h"
#include "microfacet_ggx.h"

/* The Fresnel-free part of the reflection BRDF, D(wm) G2(wi, wo) / (4 cos θi cos θo),
 * for wi = (xi, yi, zi), wo = (xo, yo, zo) and their unit half vector wm = (hx, hy, hz)
 * (frame.h half_vector) given in a frame in which the GGX axes are turned by φ (cos_phi,
 * sin_phi) about z (frame.h to_layer_frame; (1, 0): the directions' own frame).  Returns 0
 * unless both directions and wm are strictly above the horizon.  Scalar and branch-free.
 * The half vector is an input, formed before anything is turned (and by the per-pair
 * kernels from the caller's float64 directions, eval_pairs.cl load_pairs): at a sharp or a
 * grazing specular peak wi + wo cancels in x and y, and turning each direction first adds
 * rounding of order ε|w| to a component that D divides by α (float32 went 1.7e3× wrong
 * at α = 1e-4, tests/test_microfacet_interface.py). */
BRDFGEN_INLINE real microfacet_reflection_dg_xyz(real xi, real yi, real zi, real xo, real yo,
                                                 real zo, real hx, real hy, real hz,
                                                 real alpha_x, real alpha_y,
                                                 real cos_phi, real sin_phi)
{
    int above = (zi > R(0.0)) & (zo > R(0.0)) & (hz > R(0.0));
    real d = ggx_d_xyz(cos_phi * hx + sin_phi * hy, cos_phi * hy - sin_phi * hx, hz, alpha_x,
                       alpha_y);
    real g = smith_g2_over_cos_xyz(cos_phi * xi + sin_phi * yi, cos_phi * yi - sin_phi * xi, zi,
                                   cos_phi * xo + sin_phi * yo, cos_phi * yo - sin_phi * xo, zo,
                                   alpha_x, alpha_y);
    real dg = R(0.25) * d * g;
    return above ? dg : R(0.0);
}

/* microfacet_reflection_dg_xyz of two real3 in the GGX axes' own frame; writes their half
 * vector to *wm (microfacet_ggx.h ggx_d: why the _xyz form exists). */
BRDFGEN_INLINE real microfacet_reflection_dg(real3 wi, real3 wo, real alpha_x, real alpha_y,
                                             real3 *wm)
{
    real3 h = half_vector(wi, wo);
    *wm = h;
    return microfacet_reflection_dg_xyz(wi.x, wi.y, wi.z, wo.x, wo.y, wo.z, h.x, h.y, h.z,
                                        alpha_x, alpha_y, R(1.0), R(0.0));
}

/* Single-interface reflection BRDF for one colour channel: F(wi·wm; eta, k) · D G2 /
 * (4 cos θi cos θo).  eta, k: relative complex IOR below / above (k = 0: dielectric). */
inline real microfacet_reflection_brdf(real3 wi, real3 wo, real alpha_x, real alpha_y,
                                       real eta, real k)
{
    real3 wm;
    real dg = microfacet_reflection_dg(wi, wo, alpha_x, alpha_y, &wm);
    if (!(dg > R(0.0))) return R(0.0);
    real cos_theta_d = dot(wi, wm);
    real f = k > R(0.0) ? fresnel_conductor(cos_theta_d, eta, k)
                        : fresnel_dielectric(cos_theta_d, eta);
    return f * dg;
}

/* Rough dielectric transmission BTDF (Walter et al. 2007 eq. 21 with the height-correlated
 * G2), for wi and wo on opposite sides.  eta = η_below / η_above (z > 0 is "above").
 * Radiance convention: the value includes the factor (η_o / η_i)², η_o the IOR on the side
 * of wo (the viewer) and η_i on the side of wi, because radiance is not conserved across an
 * interface (L/η² is; Veach 1997 §5.2).  Multiply by (η_i/η_o)² for importance transport.
 * Returns 0 for same-side pairs, back-facing microfacets, or degenerate half vectors. */
inline real dielectric_btdf(real3 wi, real3 wo, real alpha_x, real alpha_y, real eta)
{
    if (!(wi.z * wo.z < R(0.0))) return R(0.0);
    /* eta_p = η(side of wi) / η(side of wo); generalised half vector wm ∝ η_i wi + η_o wo, turned to +z. */
    real eta_p = wi.z < R(0.0) ? eta : R(1.0) / eta;
    real3 wm = wi * eta_p + wo;
    real len2 = dot(wm, wm);
    if (!(len2 > R(0.0))) return R(0.0);
    wm = wm * rsqrt(len2);
    if (wm.z < R(0.0)) wm = -wm;
    real wi_m = dot(wi, wm), wo_m = dot(wo, wm);
    /* Microfacets seen from the back by either direction carry no light (Walter eq. 21's χ+). */
    if (!(wi_m * wi.z > R(0.0)) || !(wo_m * wo.z > R(0.0))) return R(0.0);
    real f = fresnel_dielectric(wo_m, eta);
    real denom = sqr(wi_m * eta_p + wo_m);
    if (!(denom > R(0.0))) return R(0.0);
    /* Walter eq. 21 divided through by η_i²: η_o² / (η_i wi·m + η_o wo·m)² =
     * 1 / (eta_p wi·m + wo·m)², which is where the radiance factor (η_o/η_i)² lives. */
    return ggx_d(wm, alpha_x, alpha_y) * (R(1.0) - f)
           * smith_g2_over_cos(wi, wo, alpha_x, alpha_y) * fabs(wi_m * wo_m / denom);
}

/* The three cases of interface_fresnel_rgb, for kernels built for one material. */
#define FRESNEL_CASE_DIELECTRIC 0      /* one IOR on every channel, k = 0 */
#define FRESNEL_CASE_CONDUCTOR 1       /* some k > 0 */
#define FRESNEL_CASE_DIELECTRIC_RGB 2  /* k = 0, IOR per channel */

/* Which FRESNEL_CASE_* an interface of relative IOR eta + i k is. */
BRDFGEN_INLINE int fresnel_case(real3 eta, real3 k)
{
    if (k.x > R(0.0) || k.y > R(0.0) || k.z > R(0.0)) return FRESNEL_CASE_CONDUCTOR;
    if (eta.x == eta.y && eta.y == eta.z) return FRESNEL_CASE_DIELECTRIC;
    return FRESNEL_CASE_DIELECTRIC_RGB;
}

/* RGB Fresnel reflectance of an interface at cos θd = wi·wm (the cosine to the
 * microfacet normal); eta, k per channel, relative to the medium above (k = 0:
 * dielectric), with its case (FRESNEL_CASE_*, fresnel_case) given, not tested per call --
 * a dielectric with one IOR costs one Fresnel evaluation, not three.  Kernels built per material pass a build-time constant: then no branch is left, while a
 * run-time test keeps PoCL from vectorising the loop over pairs (docs/performance.md). */
BRDFGEN_INLINE real3 interface_fresnel_rgb_case(real c, real3 eta, real3 k, int fresnel_case)
{
    if (fresnel_case == FRESNEL_CASE_CONDUCTOR)
        return (real3)(fresnel_conductor(c, eta.x, k.x), fresnel_conductor(c, eta.y, k.y),
                       fresnel_conductor(c, eta.z, k.z));
    if (fresnel_case == FRESNEL_CASE_DIELECTRIC) {
        real fd = fresnel_dielectric(c, eta.x);
        return (real3)(fd, fd, fd);
    }
    return (real3)(fresnel_dielectric(c, eta.x), fresnel_dielectric(c, eta.y),
                   fresnel_dielectric(c, eta.z));
}

/* The same with the case found per call. */
BRDFGEN_INLINE real3 interface_fresnel_rgb(real c, real3 eta, real3 k)
{
    return interface_fresnel_rgb_case(c, eta, k, fresnel_case(eta, k));
}

/* RGB reflection BRDF of one interface whose frame is turned by φ about z (cos_phi,
 * sin_phi), for surface-frame directions wi = (xi, yi, zi), wo = (xo, yo, zo) and their
 * unit half vector (hx, hy, hz) (frame.h half_vector); eta, k per channel, relative to the
 * medium above; fresnel_case: FRESNEL_CASE_* of (eta, k).  D G2 is computed once, the
 * Fresnel factor per channel; writes (*f_r, *f_g, *f_b).  Scalar and branch-free with a
 * constant case: the per-pair kernels (eval_pairs.cl, eval_brdf.cl) vectorise it. */
BRDFGEN_INLINE void interface_reflection_rgb_xyz(real xi, real yi, real zi, real xo, real yo,
                                                 real zo, real hx, real hy, real hz,
                                                 real alpha_x, real alpha_y,
                                                 real cos_phi, real sin_phi, real eta_r,
                                                 real eta_g, real eta_b, real k_r, real k_g,
                                                 real k_b, int fresnel_case, real *f_r,
                                                 real *f_g, real *f_b)
{
    real dg = microfacet_reflection_dg_xyz(xi, yi, zi, xo, yo, zo, hx, hy, hz, alpha_x,
                                           alpha_y, cos_phi, sin_phi);
    /* dg is 0 for every pair it rejects (and the Fresnel factor finite): no branch */
    real c = xi * hx + yi * hy + zi * hz;
    real fr, fg, fb;
    if (fresnel_case == FRESNEL_CASE_CONDUCTOR) {
        fr = fresnel_conductor(c, eta_r, k_r);
        fg = fresnel_conductor(c, eta_g, k_g);
        fb = fresnel_conductor(c, eta_b, k_b);
    } else if (fresnel_case == FRESNEL_CASE_DIELECTRIC) {
        fr = fresnel_dielectric(c, eta_r);
        fg = fr;
        fb = fr;
    } else {
        fr = fresnel_dielectric(c, eta_r);
        fg = fresnel_dielectric(c, eta_g);
        fb = fresnel_dielectric(c, eta_b);
    }
    *f_r = fr * dg;
    *f_g = fg * dg;
    *f_b = fb * dg;
}

/* interface_reflection_rgb_xyz of real3 directions and colours, the half vector formed
 * here and the Fresnel case found per call (interface_fresnel_rgb). */
BRDFGEN_INLINE real3 interface_reflection_rgb(real3 wi, real3 wo, real alpha_x, real alpha_y,
                                              real cos_phi, real sin_phi, real3 eta, real3 k)
{
    real3 h = half_vector(wi, wo);
    real r, g, b;
    interface_reflection_rgb_xyz(wi.x, wi.y, wi.z, wo.x, wo.y, wo.z, h.x, h.y, h.z, alpha_x,
                                 alpha_y, cos_phi, sin_phi, eta.x, eta.y, eta.z, k.x, k.y, k.z,
                                 fresnel_case(eta, k), &r, &g, &b);
    return (real3)(r, g, b);
}

#endif
