/* microfacet_interface.h -- one rough interface as a BSDF: the microfacet reflection BRDF
 * (dielectric or conductor) and the dielectric transmission BTDF (Walter et al. 2007,
 * "Microfacet Models for Refraction through Rough Surfaces", eqs. 20-21).
 *
 * wi points toward the light, wo toward the viewer, both in the layer's own frame
 * (frame.h: to_layer_frame).  Values are f in 1/sr without the cosine (DESIGN.md §1).
 * Twin: brdfgen/reference/microfacet_interface.py.
 */
#ifndef BRDFGEN_MICROFACET_INTERFACE_H
#define BRDFGEN_MICROFACET_INTERFACE_H
#include "brdfgen_real.h"
#include "frame.h"
#include "fresnel.h"
#include "microfacet_ggx.h"

/* The Fresnel-free part of the reflection BRDF, D(wm) G2(wi, wo) / (4 cos θi cos θo),
 * with wm the half vector.  Returns 0 unless both directions are strictly above the
 * horizon; writes the half vector to *wm (needed for the Fresnel factor). */
inline real microfacet_reflection_dg(real3 wi, real3 wo, real alpha_x, real alpha_y, real3 *wm)
{
    *wm = half_vector(wi, wo);
    if (!(wi.z > R(0.0)) || !(wo.z > R(0.0)) || !((*wm).z > R(0.0))) return R(0.0);
    return R(0.25) * ggx_d(*wm, alpha_x, alpha_y) * smith_g2_over_cos(wi, wo, alpha_x, alpha_y);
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

/* RGB Fresnel reflectance of an interface at cos θd = wi·wm (the cosine to the
 * microfacet normal); eta, k per channel, relative to the medium above (k = 0: dielectric). */
inline real3 interface_fresnel_rgb(real c, real3 eta, real3 k)
{
    if (k.x == R(0.0) && k.y == R(0.0) && k.z == R(0.0) && eta.x == eta.y && eta.y == eta.z) {
        /* a dielectric (one IOR on every channel): one Fresnel evaluation, not three */
        real fd = fresnel_dielectric(c, eta.x);
        return (real3)(fd, fd, fd);
    }
    if (k.x > R(0.0) || k.y > R(0.0) || k.z > R(0.0))
        return (real3)(fresnel_conductor(c, eta.x, k.x), fresnel_conductor(c, eta.y, k.y),
                       fresnel_conductor(c, eta.z, k.z));
    return (real3)(fresnel_dielectric(c, eta.x), fresnel_dielectric(c, eta.y),
                   fresnel_dielectric(c, eta.z));
}

/* RGB reflection BRDF of one interface whose frame is turned by φ about z (cos_phi,
 * sin_phi), for surface-frame directions; eta, k per channel, relative to the medium above.
 * The half vector and D G2 are computed once, the Fresnel factor per channel. */
inline real3 interface_reflection_rgb(real3 wi, real3 wo, real alpha_x, real alpha_y,
                                      real cos_phi, real sin_phi, real3 eta, real3 k)
{
    real3 wi_l = to_layer_frame(wi, cos_phi, sin_phi);
    real3 wo_l = to_layer_frame(wo, cos_phi, sin_phi);
    real3 wm;
    real dg = microfacet_reflection_dg(wi_l, wo_l, alpha_x, alpha_y, &wm);
    if (!(dg > R(0.0))) return (real3)(R(0.0), R(0.0), R(0.0));
    return interface_fresnel_rgb(dot(wi_l, wm), eta, k) * dg;
}

#endif
