/* mc_layered.h -- the Monte Carlo ground truth of a layered stack (docs/design.md §2; issue 6).
 *
 * A position-free random walk (Guo, Hašan & Zhao 2018, "Position-free Monte Carlo
 * simulation for arbitrary layered BSDFs", TOG 37(6); pbrt-v4 LayeredBxDF::f as the
 * template, docs/model.md §4.2) through exactly the stacks of the analytic
 * model: every interface a full rough microfacet BSDF in its own rotated frame (anisotropic
 * GGX, exact Fresnel, VNDF sampling, dielectric reflection + transmission with the
 * radiance η² factor of microfacet_interface.h, conductor reflection), media with absorption
 * exp(-σa ℓ) per channel and optional Henyey-Greenstein scattering sampled as free flights in
 * depth z, a dielectric base losing what it transmits.  Lateral positions are ignored (an
 * infinite flat slab), so only directions and depths are tracked.
 *
 * Two walks:
 *  - mc_eval_sample: one sample of f(wi, wo) minus the top interface's own reflection (added
 *    analytically by the caller, as pbrt does).  Eye path from wo, transmission through the
 *    top, plus one "virtual light" direction wl sampled through the top from wi.  Every vertex
 *    that sees the top directly (the interface under region 1, hit from above or crossed
 *    from below, and scattering events inside region 1) gets next-event estimation along -wl;
 *    every direction the walk samples upward inside region 1 is also connected to wi through
 *    the top's BTDF; the two are combined with the power heuristic (Veach 1997 §9.2).
 *    Deeper vertices reach the light through the sampled transmission at interface 1, which
 *    is itself such a vertex, so every path from wo to wi is counted exactly once.  (Under an
 *    index-matched top the light is a delta and NEE reaches down through index-matched
 *    interfaces: see mc_eval_sample.)
 *  - mc_forward_sample: the forward walk from wi without NEE (docs/model.md §4.3): the exit
 *    direction, its weight (f cos θo / pdf) and the deepest interface the path reached.
 *
 * Conventions: directions in the surface frame, pointing away from the vertex; w is the
 * direction the walk travels.  At a vertex the BSDF is f(light side, viewer side): the eye
 * walk samples the light side from the viewer side (MC_RADIANCE), the light sample and the
 * forward walk the viewer side from the light side (MC_IMPORTANCE).  Both evaluate the same
 * radiance-form f, so a transmission weight carries (η_viewer/η_light)² in the first mode
 * and no η factor in the second (microfacet_interface.h; Veach 1997 §5.2).
 * Twin: brdfgen/reference/mc_layered.py (same names; vectorised over samples).
 * Why one header of ~600 lines: both walks share the vertex sampling, the BSDF evaluation
 * in the two transport modes and the free flights; the walk is one concept (and one twin).
 */
#ifndef BRDFGEN_MC_LAYERED_H
#define BRDFGEN_MC_LAYERED_H
#include "brdfgen_real.h"
#include "frame.h"
#include "fresnel.h"
#include "microfacet_ggx.h"
#include "microfacet_interface.h"
#include "mc_rng.h"

/* One row per interface, top to bottom, written by brdfgen/reference/mc_layered.py
 * (mc_stack) from Material.pack(); the medium fields describe the slab *below* the
 * interface (zeros when there is none).  IORs are relative to the region above. */
#define MC_AX 0
#define MC_AY 1
#define MC_COS_PHI 2
#define MC_SIN_PHI 3
#define MC_CONDUCTOR 4     /* 1: conductor (only ever the last interface) */
#define MC_ETA 5           /* η_below / η_above (dielectric; conductor: mean of MC_ETA_RGB) */
#define MC_ETA_RGB 6       /* 3: relative η per channel */
#define MC_K_RGB 9         /* 3: relative κ per channel (dielectric: 0) */
#define MC_ETA_BELOW 12    /* absolute IOR of the region below (for the flux weight) */
#define MC_THICKNESS 13    /* medium below: thickness */
#define MC_SIGMA_A 14      /* 3: absorption per unit length, RGB */
#define MC_SIGMA_S 17      /* scattering per unit length */
#define MC_HG_G 18         /* Henyey-Greenstein g */
#define MC_STRIDE 19

/* Sampling flags (which lobes a vertex may sample) and transport modes. */
#define MC_REFLECT 1
#define MC_TRANSMIT 2
#define MC_BOTH 3
#define MC_RADIANCE 0
#define MC_IMPORTANCE 1

#define MC_MAX_DEPTH 100   /* default events per walk (pbrt-v4 uses 10; TIR traps need more) */
#define MC_RR_DEPTH 3      /* Russian roulette after this many events, pbrt-v4's rule */
/* Directions closer to the horizon than this are dropped: they carry a solid angle of
 * ~1e-6 sr and would make d/|cos| overflow. */
#define MC_MIN_COS R(1e-6)
/* A dielectric whose relative IOR is 1 within this is no interface at all: light passes
 * straight through whatever its roughness (the microfacet BTDF degenerates to a delta). */
#define MC_INDEX_MATCH_TOL R(1e-6)

/* What a BSDF sampler returns.  weight = f |cos w| / pdf (RGB), pdf the solid-angle density
 * of w including the reflect/transmit choice; delta marks an index-matched pass-through
 * (pdf is then meaningless and MIS must treat the vertex as specular). */
typedef struct {
    real3 w;
    real3 weight;
    real pdf;
    int ok;
    int transmitted;
    int delta;
} mc_sample;

inline real3 mc_zero3(void) { return (real3)(R(0.0), R(0.0), R(0.0)); }

inline real3 mc_mirror_z(real3 w) { return (real3)(w.x, w.y, -w.z); }

/* 1 while some channel still carries energy (a walk whose throughput underflowed to 0, e.g.
 * in an opaque medium, stops instead of exiting with zero weight). */
inline int mc_nonzero3(real3 b) { return b.x > R(0.0) || b.y > R(0.0) || b.z > R(0.0); }

inline real3 mc_eta_rgb(__global const real *iface)
{
    return (real3)(iface[MC_ETA_RGB], iface[MC_ETA_RGB + 1], iface[MC_ETA_RGB + 2]);
}

inline real3 mc_k_rgb(__global const real *iface)
{
    return (real3)(iface[MC_K_RGB], iface[MC_K_RGB + 1], iface[MC_K_RGB + 2]);
}

inline real3 mc_sigma_a(__global const real *iface)
{
    return (real3)(iface[MC_SIGMA_A], iface[MC_SIGMA_A + 1], iface[MC_SIGMA_A + 2]);
}

/* 1 if the interface is an index-matched dielectric (see MC_INDEX_MATCH_TOL). */
inline int mc_index_matched(__global const real *iface)
{
    return iface[MC_CONDUCTOR] == R(0.0) && fabs(iface[MC_ETA] - R(1.0)) <= MC_INDEX_MATCH_TOL;
}

/* Beer-Lambert transmittance exp(-σ d / |cos|) of a slab of thickness d crossed along a
 * direction with |cos θ| = abs_cos (> MC_MIN_COS); 1 for d = 0. */
inline real3 mc_transmittance(real3 sigma, real d, real abs_cos)
{
    if (!(d > R(0.0))) return (real3)(R(1.0), R(1.0), R(1.0));
    return exp(-sigma * (d / abs_cos));
}

/* Power heuristic with β = 2 (Veach 1997 eq. 9.13) for one sample of each strategy:
 * p_this² / (p_this² + p_other²), written as a ratio so large pdfs cannot overflow. */
inline real mc_power_heuristic(real p_this, real p_other)
{
    if (!(p_this > R(0.0))) return R(0.0);
    real r = p_other / p_this;
    return R(1.0) / (R(1.0) + r * r);
}

/* f(wl, wv) of one interface (1/sr, RGB, radiance form): wl on the light side, wv on the
 * viewer side, surface frame.  Same side: microfacet reflection (from below, the mirror
 * image with η inverted); opposite sides: the dielectric BTDF.  0 for an index-matched
 * interface (its transmission is a delta). */
inline real3 mc_interface_f(__global const real *iface, real3 wl, real3 wv)
{
    if (mc_index_matched(iface)) return mc_zero3();
    real ax = iface[MC_AX], ay = iface[MC_AY];
    real c = iface[MC_COS_PHI], s = iface[MC_SIN_PHI];
    if (wl.z > R(0.0) && wv.z > R(0.0))
        return interface_reflection_rgb(wl, wv, ax, ay, c, s, mc_eta_rgb(iface), mc_k_rgb(iface));
    if (iface[MC_CONDUCTOR] != R(0.0)) return mc_zero3();
    real eta = iface[MC_ETA];
    if (wl.z < R(0.0) && wv.z < R(0.0)) {
        real e = R(1.0) / eta;
        return interface_reflection_rgb(mc_mirror_z(wl), mc_mirror_z(wv), ax, ay, c, s,
                                        (real3)(e, e, e), mc_zero3());
    }
    real t = dielectric_btdf(to_layer_frame(wl, c, s), to_layer_frame(wv, c, s), ax, ay, eta);
    return (real3)(t, t, t);
}

/* Solid-angle pdf with which mc_sample_interface(iface, v, flags, ...) returns l.
 * Reflection: D_v(m) / (4 v·m) (Heitz 2018 eq. 17), transmission: D_v(m) η² |l·m| /
 * (v·m + η l·m)² (Walter et al. 2007 eq. 17 with the generalised half vector m ∝ v + η l),
 * each times the probability of choosing that lobe (F or 1 - F at m) under MC_BOTH. */
inline real mc_interface_pdf(__global const real *iface, real3 v, real3 l, int flags)
{
    if (mc_index_matched(iface)) return R(0.0);
    real ax = iface[MC_AX], ay = iface[MC_AY];
    real c = iface[MC_COS_PHI], s = iface[MC_SIN_PHI];
    real3 vl = to_layer_frame(v, c, s), ll = to_layer_frame(l, c, s);
    if (vl.z == R(0.0)) return R(0.0);
    real eta = iface[MC_ETA];
    if (vl.z < R(0.0)) {
        vl = mc_mirror_z(vl);
        ll = mc_mirror_z(ll);
        eta = R(1.0) / eta;
    }
    int conductor = iface[MC_CONDUCTOR] != R(0.0);
    if (ll.z > R(0.0)) {
        if (!(flags & MC_REFLECT)) return R(0.0);
        real3 m = half_vector(vl, ll);
        real vm = dot(vl, m);
        if (!(m.z > R(0.0)) || !(vm > R(0.0))) return R(0.0);
        real p = ggx_vndf_pdf(vl, m, ax, ay) / (R(4.0) * vm);
        if (flags == MC_BOTH && !conductor) p *= fresnel_dielectric(vm, eta);
        return p;
    }
    if (!(ll.z < R(0.0)) || !(flags & MC_TRANSMIT) || conductor) return R(0.0);
    real3 m = vl + eta * ll;
    real len2 = dot(m, m);
    if (!(len2 > R(0.0))) return R(0.0);
    m = m * rsqrt(len2);
    if (m.z < R(0.0)) m = -m;
    real vm = dot(vl, m), lm = dot(ll, m);
    if (!(vm > R(0.0)) || !(lm < R(0.0))) return R(0.0);
    real denom = sqr(vm + eta * lm);
    if (!(denom > R(0.0))) return R(0.0);
    real p = ggx_vndf_pdf(vl, m, ax, ay) * eta * eta * fabs(lm) / denom;
    if (flags == MC_BOTH) p *= R(1.0) - fresnel_dielectric(vm, eta);
    return p;
}

/* Sample the interface from the given direction v (pointing away from it, either side):
 * a visible normal m (Heitz 2018), then reflection or refraction about m -- chosen with
 * probability F(v·m) under MC_BOTH, forced by MC_REFLECT / MC_TRANSMIT (the forced lobe's
 * weight then carries F or 1 - F).  A conductor only reflects.  Weight = f |cos l| / pdf:
 * reflection F G2/G1 (or G2/G1 when chosen by F), transmission (1 - F) G2/G1 (or G2/G1)
 * times 1/η² in MC_RADIANCE mode (v on the viewer side; η = η_l/η_v), times 1 in
 * MC_IMPORTANCE mode (v on the light side).  uc chooses the lobe, (u1, u2) the normal.
 * A conductor seen from below fails (ok = 0), as its f and pdf are 0 there. */
inline mc_sample mc_sample_interface(__global const real *iface, real3 v, int flags, int mode,
                                     real uc, real u1, real u2)
{
    mc_sample s;
    s.w = mc_zero3();
    s.weight = mc_zero3();
    s.pdf = R(0.0);
    s.ok = 0;
    s.transmitted = 0;
    s.delta = 0;
    if (mc_index_matched(iface)) {
        if (flags & MC_TRANSMIT) {
            s.w = -v;
            s.weight = (real3)(R(1.0), R(1.0), R(1.0));
            s.ok = 1;
            s.transmitted = 1;
            s.delta = 1;
        }
        return s;
    }
    int conductor = iface[MC_CONDUCTOR] != R(0.0);
    if (conductor && !(flags & MC_REFLECT)) return s;
    real ax = iface[MC_AX], ay = iface[MC_AY];
    real c = iface[MC_COS_PHI], sn = iface[MC_SIN_PHI];
    real3 vl = to_layer_frame(v, c, sn);
    if (vl.z == R(0.0)) return s;
    int below = vl.z < R(0.0);
    if (below && conductor) return s;   /* nothing reaches a conductor from below */
    real eta = iface[MC_ETA];
    if (below) {
        vl = mc_mirror_z(vl);
        eta = R(1.0) / eta;
    }
    real3 m = sample_ggx_vndf(vl, ax, ay, u1, u2);
    real vm = dot(vl, m);
    real g1 = smith_g1(vl, ax, ay);
    if (!(vm > R(0.0)) || !(g1 > R(0.0))) return s;
    /* the Fresnel factor of mc_interface_f's reflection, at the sampled normal */
    real3 fr = conductor ? interface_fresnel_rgb(vm, mc_eta_rgb(iface), mc_k_rgb(iface))
                         : interface_fresnel_rgb(vm, (real3)(eta, eta, eta), mc_zero3());
    int do_reflect;
    real3 factor;
    real pchoice = R(1.0);
    if (conductor || flags == MC_REFLECT) {
        do_reflect = 1;
        factor = fr;
    } else if (flags == MC_TRANSMIT) {
        do_reflect = 0;
        factor = (real3)(R(1.0), R(1.0), R(1.0)) - fr;
    } else {
        do_reflect = uc < fr.x;
        factor = (real3)(R(1.0), R(1.0), R(1.0));
        pchoice = do_reflect ? fr.x : R(1.0) - fr.x;
    }
    real3 l;
    real vndf = ggx_vndf_pdf(vl, m, ax, ay);
    if (do_reflect) {
        l = reflect(vl, m);
        if (!(l.z > MC_MIN_COS)) return s;
        s.weight = factor * (smith_g2(vl, l, ax, ay) / g1);
        s.pdf = pchoice * vndf / (R(4.0) * vm);
    } else {
        if (!refract(vl, m, eta, &l)) return s;
        if (!(l.z < -MC_MIN_COS)) return s;
        real radiance = mode == MC_RADIANCE ? R(1.0) / (eta * eta) : R(1.0);
        s.weight = factor * (smith_g2(vl, l, ax, ay) / g1 * radiance);
        real lm = dot(l, m);
        real denom = sqr(vm + eta * lm);
        if (!(denom > R(0.0))) return s;
        s.pdf = pchoice * vndf * eta * eta * fabs(lm) / denom;
        s.transmitted = 1;
    }
    if (below) l = mc_mirror_z(l);
    l = l * rsqrt(dot(l, l));
    s.w = from_layer_frame(l, c, sn);
    s.ok = s.weight.x > R(0.0) || s.weight.y > R(0.0) || s.weight.z > R(0.0);
    return s;
}

/* Henyey-Greenstein phase function (1/sr) of the angle between the incoming and outgoing
 * travel directions: (1 - g²) / (4π (1 + g² - 2g cos)^{3/2}) (Henyey & Greenstein 1941). */
inline real hg_phase(real cos_theta, real g)
{
    real denom = R(1.0) + g * g - R(2.0) * g * cos_theta;
    return R(0.25) * BRDFGEN_INV_PI * (R(1.0) - g * g) / (denom * sqrt(denom));
}

/* Orthonormal basis (t1, t2) completing the unit vector n (Duff et al. 2017, "Building an
 * orthonormal basis, revisited", JCGT 6(1), listing 3): branch-free, no trig. */
inline void mc_onb(real3 n, real3 *t1, real3 *t2)
{
    real sign = copysign(R(1.0), n.z);
    real a = R(-1.0) / (sign + n.z);
    real b = n.x * n.y * a;
    *t1 = (real3)(R(1.0) + sign * n.x * n.x * a, sign * b, -sign * n.x);
    *t2 = (real3)(b, sign + n.y * n.y * a, -n.y);
}

/* A new travel direction after scattering, distributed as hg_phase(dot(w, w'), g): the
 * inverse CDF of the HG cosine (pbrt-v4 SampleHenyeyGreenstein, in travel directions),
 * azimuth 2π u2.  One sincos per scattering event. */
inline real3 sample_hg(real3 w, real g, real u1, real u2)
{
    real cos_t;
    if (fabs(g) < R(1e-3)) {
        cos_t = R(1.0) - R(2.0) * u1;
    } else {
        real sq = (R(1.0) - g * g) / (R(1.0) - g + R(2.0) * g * u1);
        cos_t = (R(1.0) + g * g - sq * sq) / (R(2.0) * g);
    }
    cos_t = fmin(fmax(cos_t, R(-1.0)), R(1.0));
    real sin_t = safe_sqrt(R(1.0) - cos_t * cos_t);
    real cphi;
    real sphi = sincos(R(2.0) * BRDFGEN_PI * u2, &cphi);
    real3 t1, t2;
    mc_onb(w, &t1, &t2);
    real3 wn = (sin_t * cphi) * t1 + (sin_t * sphi) * t2 + cos_t * w;
    return wn * rsqrt(dot(wn, wn));
}

/* The free flight of a walk travelling along w through the medium of `region` (the
 * mc_stack row whose medium fields describe it) from depth *z: with scattering (σs > 0)
 * a distance ℓ = −ln(1 − u)/σs sampled on σs alone, absorption staying a weight
 * exp(−σa ℓ), so one scalar distance serves all three channels.  Returns 1 if the walk
 * scatters inside the slab (*z the new depth, *beta times exp(−σa ℓ)); else 0, the walk
 * reaching the slab's boundary along w (*beta times the absorption to it, Beer-Lambert
 * for a non-scattering slab; *z unchanged). */
inline int mc_free_flight(__global const real *region, real3 w, real u, real *z, real3 *beta)
{
    real d = region[MC_THICKNESS];
    real3 sa = mc_sigma_a(region);
    real ss = region[MC_SIGMA_S];
    if (ss > R(0.0) && d > R(0.0)) {
        real ell = -log(R(1.0) - u) / ss;
        real zn = w.z < R(0.0) ? *z + ell * fabs(w.z) : *z - ell * fabs(w.z);
        if (zn > R(0.0) && zn < d) {
            *beta *= exp(-sa * ell);
            *z = zn;
            return 1;
        }
        *beta *= exp(-sa * ((w.z < R(0.0) ? d - *z : *z) / fabs(w.z)));
    } else {
        *beta *= mc_transmittance(sa, d, fabs(w.z));
    }
    return 0;
}

/* Russian roulette (pbrt-v4 LayeredBxDF): after MC_RR_DEPTH events a path whose largest
 * flux throughput is below 1/4 survives with probability that throughput.  Returns 0 to
 * terminate; else 1 and rescales *beta.  flux_scale turns beta into a flux throughput
 * (η_region² in radiance mode, whose β carries 1/η² inside a denser layer). */
inline int mc_russian_roulette(real3 *beta, real flux_scale, int depth, mc_rng *g)
{
    real bmax = fmax((*beta).x, fmax((*beta).y, (*beta).z)) * flux_scale;
    if (depth <= MC_RR_DEPTH || !(bmax < R(0.25))) return 1;
    real q = fmax(R(0.0), R(1.0) - bmax);
    real u[4];
    mc_rng_next4(g, u);
    if (u[0] < q) return 0;
    *beta = *beta / (R(1.0) - q);
    return 1;
}

/* The exit connection of mc_eval_sample: the walk's throughput beta along an upward
 * direction w in region 1, just sampled with density pdf (delta: by an index-matched
 * pass-through, which MIS must trust fully), joined to wi through the top's BTDF and
 * weighted by the power heuristic against the virtual light's pdf; tr: the unscattered
 * transmittance from the vertex to the top along w. */
inline real3 mc_exit_connection(__global const real *top, real3 wi, real3 w, real3 beta,
                                real pdf, int delta, real3 tr)
{
    real3 fo = mc_interface_f(top, wi, -w);
    real wmis = delta ? R(1.0)
              : mc_power_heuristic(pdf, mc_interface_pdf(top, wi, -w, MC_TRANSMIT));
    return beta * fo * tr * wmis;
}

/* Transmittance along the light direction (|cos| = abs_cos) across regions 1 .. r-1
 * fully, unscattered (extinction σa + σs): what a connection from region r crosses on its
 * way to the top when the interfaces in between are index-matched (see mc_eval_sample). */
inline real3 mc_light_transmittance(__global const real *stack, int r, real abs_cos)
{
    real3 t = (real3)(R(1.0), R(1.0), R(1.0));
    for (int q = 1; q < r; ++q) {
        __global const real *row = stack + (q - 1) * MC_STRIDE;
        t *= mc_transmittance(mc_sigma_a(row) + row[MC_SIGMA_S], row[MC_THICKNESS], abs_cos);
    }
    return t;
}

/* One sample of f(wi, wo) - f_top,R(wi, wo) (1/sr, RGB): see the header comment.  The
 * estimator is unbiased up to the truncation after max_depth events (MC_MAX_DEPTH by
 * default; what it drops is the light still trapped then, e.g. under TIR).
 * NEE happens in regions 1 .. r_nee.  r_nee = 1, except under an index-matched top, whose
 * BTDF is a delta: the light then runs straight down along wl = -wi through it and through
 * the index-matched interfaces below it, and every vertex above the first real interface
 * connects to it with weight 1 (the exit connection is never used: it has probability 0).
 * Degenerate input (either direction at or below the horizon, fewer than two interfaces,
 * a conductor on top) gives 0 without drawing. */
inline real3 mc_eval_sample(__global const real *stack, int n_if, real3 wi, real3 wo,
                            int max_depth, mc_rng *g)
{
    real3 f = mc_zero3();
    __global const real *top = stack;
    if (n_if < 2 || !(wi.z > R(0.0)) || !(wo.z > R(0.0)) || top[MC_CONDUCTOR] != R(0.0))
        return f;
    real u[4];
    /* The virtual light: a direction wl below the top, sampled from wi (pbrt's "wis"). */
    mc_rng_next4(g, u);
    mc_sample ls = mc_sample_interface(top, wi, MC_TRANSMIT, MC_IMPORTANCE, u[0], u[1], u[2]);
    int top_delta = mc_index_matched(top);
    int light_ok = ls.ok;
    real3 wl = ls.w;
    real3 ua = -wl;                                                     /* toward the light */
    real light_fpdf = light_ok ? ls.weight.x / fabs(wl.z) : R(0.0);   /* f_top / pdf */
    real light_pdf = (light_ok && !top_delta) ? mc_interface_pdf(top, wi, wl, MC_TRANSMIT)
                                              : R(0.0);
    int r_nee = 1;
    if (top_delta)
        while (r_nee <= n_if - 2 && mc_index_matched(stack + r_nee * MC_STRIDE)) ++r_nee;
    /* Region 1 (under the top): every exit connection crosses it unscattered. */
    real d1 = top[MC_THICKNESS];
    real3 ext1 = mc_sigma_a(top) + top[MC_SIGMA_S];
    /* The eye path enters through the top. */
    mc_rng_next4(g, u);
    mc_sample es = mc_sample_interface(top, wo, MC_TRANSMIT, MC_RADIANCE, u[0], u[1], u[2]);
    if (!es.ok) return f;
    real3 beta = es.weight;
    real3 w = es.w;
    int r = 1;          /* region: between interface r-1 and interface r */
    real z = R(0.0);    /* depth below the top of region r (scattering media only) */
    for (int depth = 0; depth < max_depth; ++depth) {
        __global const real *above = stack + (r - 1) * MC_STRIDE;  /* holds region r's medium */
        real eta_r = above[MC_ETA_BELOW];
        if (!mc_russian_roulette(&beta, eta_r * eta_r, depth, g)) break;
        mc_rng_next4(g, u);
        real d = above[MC_THICKNESS];
        real3 ext = mc_sigma_a(above) + above[MC_SIGMA_S];
        int scattered = mc_free_flight(above, w, u[0], &z, &beta);
        if (!mc_nonzero3(beta)) break;
        if (scattered) {
            real hg = above[MC_HG_G];
            real3 wn = sample_hg(w, hg, u[2], u[3]);
            if (r <= r_nee && light_ok) {
                /* NEE along -wl (no cosine at a medium vertex). */
                real p = hg_phase(dot(w, ua), hg);
                real wmis = top_delta ? R(1.0) : mc_power_heuristic(light_pdf, p);
                f += beta * mc_transmittance(ext, z, fabs(ua.z))
                     * mc_light_transmittance(stack, r, fabs(ua.z))
                     * (p * light_fpdf * wmis);
            }
            if (r == 1 && !top_delta && wn.z > MC_MIN_COS)  /* ... and straight out */
                f += mc_exit_connection(top, wi, wn, beta, hg_phase(dot(w, wn), hg), 0,
                                        mc_transmittance(ext, z, wn.z));
            w = wn;
            if (!(fabs(w.z) > MC_MIN_COS)) break;
            continue;
        }
        real3 v = -w;
        if (w.z < R(0.0)) {
            /* The interface below region r, hit from above. */
            __global const real *iface = stack + r * MC_STRIDE;
            int flags = (r == n_if - 1) ? MC_REFLECT : MC_BOTH;  /* the base loses T */
            if (r <= r_nee && light_ok && !mc_index_matched(iface)) {
                real3 fr = mc_interface_f(iface, ua, v);
                real wmis = top_delta ? R(1.0)
                          : mc_power_heuristic(light_pdf, mc_interface_pdf(iface, v, ua, flags));
                f += beta * fr * mc_transmittance(ext, d, fabs(ua.z))
                     * mc_light_transmittance(stack, r, fabs(ua.z))
                     * (fabs(ua.z) * light_fpdf * wmis);
            }
            mc_sample s = mc_sample_interface(iface, v, flags, MC_RADIANCE, u[1], u[2], u[3]);
            if (!s.ok) break;
            beta *= s.weight;
            w = s.w;
            if (s.transmitted) {
                r += 1;
                z = R(0.0);
            } else {
                z = d;
                if (r == 1 && !top_delta)
                    f += mc_exit_connection(top, wi, w, beta, s.pdf, s.delta,
                                            mc_transmittance(ext1, d1, w.z));
            }
        } else {
            /* The interface above region r, hit from below.  At the top only reflection is
             * sampled: leaving is counted by the connections above. */
            int k = r - 1;
            __global const real *iface = stack + k * MC_STRIDE;
            int flags = k == 0 ? MC_REFLECT : MC_BOTH;
            if (k >= 1 && k <= r_nee && light_ok && !mc_index_matched(iface)) {
                real3 ft = mc_interface_f(iface, ua, v);
                real wmis = top_delta ? R(1.0)
                          : mc_power_heuristic(light_pdf, mc_interface_pdf(iface, v, ua, flags));
                f += beta * ft * mc_light_transmittance(stack, k + 1, fabs(ua.z))
                     * (fabs(ua.z) * light_fpdf * wmis);
            }
            mc_sample s = mc_sample_interface(iface, v, flags, MC_RADIANCE, u[1], u[2], u[3]);
            if (!s.ok) break;
            beta *= s.weight;
            w = s.w;
            if (s.transmitted) {
                r -= 1;
                z = stack[(r - 1) * MC_STRIDE + MC_THICKNESS];
                if (r == 1 && !top_delta)
                    f += mc_exit_connection(top, wi, w, beta, s.pdf, s.delta,
                                            mc_transmittance(ext1, d1, w.z));
            } else {
                z = R(0.0);
            }
        }
    }
    return f;
}

/* One forward walk from wi (no NEE; docs/model.md §4.3) of at most max_depth events.  Returns
 * the deepest interface the path reached (0 = the top), or -1 if it did not leave through
 * the top (absorbed, lost in the substrate, terminated); *w_exit and *weight (f cos θo /
 * pdf of the exit direction, RGB) are 0 then.  The histogram of exits weighted by *weight
 * has density f(wi, wo) cos θo. */
inline int mc_forward_sample(__global const real *stack, int n_if, real3 wi, int max_depth,
                             mc_rng *g, real3 *w_exit, real3 *weight)
{
    *w_exit = mc_zero3();
    *weight = mc_zero3();
    if (!(wi.z > R(0.0)) || n_if < 1) return -1;
    real u[4];
    mc_rng_next4(g, u);
    mc_sample s = mc_sample_interface(stack, wi, n_if > 1 ? MC_BOTH : MC_REFLECT, MC_IMPORTANCE,
                                      u[0], u[1], u[2]);
    if (!s.ok) return -1;
    real3 beta = s.weight;
    if (!s.transmitted) {
        *w_exit = s.w;
        *weight = beta;
        return 0;
    }
    real3 w = s.w;
    int r = 1, deepest = 0;
    real z = R(0.0);
    for (int depth = 0; depth < max_depth; ++depth) {
        __global const real *above = stack + (r - 1) * MC_STRIDE;
        if (!mc_russian_roulette(&beta, R(1.0), depth, g)) break;
        mc_rng_next4(g, u);
        real d = above[MC_THICKNESS];
        int scattered = mc_free_flight(above, w, u[0], &z, &beta);
        if (!mc_nonzero3(beta)) break;
        if (scattered) {
            w = sample_hg(w, above[MC_HG_G], u[2], u[3]);
            if (!(fabs(w.z) > MC_MIN_COS)) break;
            continue;
        }
        real3 v = -w;
        if (w.z < R(0.0)) {
            deepest = max(deepest, r);
            int flags = (r == n_if - 1) ? MC_REFLECT : MC_BOTH;
            s = mc_sample_interface(stack + r * MC_STRIDE, v, flags, MC_IMPORTANCE,
                                    u[1], u[2], u[3]);
            if (!s.ok) break;
            beta *= s.weight;
            w = s.w;
            if (s.transmitted) {
                r += 1;
                z = R(0.0);
            } else {
                z = d;
            }
        } else {
            s = mc_sample_interface(stack + (r - 1) * MC_STRIDE, v, MC_BOTH, MC_IMPORTANCE,
                                    u[1], u[2], u[3]);
            if (!s.ok) break;
            beta *= s.weight;
            w = s.w;
            if (s.transmitted) {
                if (r == 1) {
                    *w_exit = w;
                    *weight = beta;
                    return deepest;
                }
                r -= 1;
                z = stack[(r - 1) * MC_STRIDE + MC_THICKNESS];
            } else {
                z = R(0.0);
            }
        }
    }
    return -1;
}

#endif
