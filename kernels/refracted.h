/* refracted.h -- the refracted-lobe layered model: every deeper interface rendered as its
 * own microfacet reflection in the medium above it, at the refracted directions
 * (docs/accuracy.md "The refracted lobes"; twin: brdfgen/reference/refracted.py).
 *
 * f(wi, wo) = f_top(wi, wo) + Σ_{k ≥ 1} [f1_k + f2_k], with, for interface k under a
 * medium of (absolute, channel-mean) IOR n_k and wi_k, wo_k the directions refracted into
 * it (projected disc scaled by 1/n_k: Snell across parallel interfaces),
 *
 *   f1_k = t(wi) t(wo) min(g(wi), g(wo)) / n_k² · F_k(wi_k·h_k) D_Σ(h_k) G2_Σ / (4 cos cos)
 *   f2_k = min(c(μi), c(μo)) · t(wi) t(wo) / n_k² · F_k D_2Σ G2_2Σ / (4 cos cos)
 *
 * t: the symmetric transmittance of the stack above along each direction's central path,
 * sqrt(T↓ min(T↑, T↓)) (T↓ seen from outside, T↑ from inside, fgt LUT); g: the round
 * trips inside the lobe, 1/(1 − r_k min(R↑, 1 − t)); Σ: the interface's own roughness
 * covariance plus the spread the rough interfaces above add on the way down (wi) and up
 * (wo), in Belcour 2018's h-space; F_k the interface's own Fresnel at the refracted half
 * vector (so an index-matched coat leaves the base exactly unchanged); f2: the light
 * totally reflected at the coat after the first bounce, re-emitted as a wider lobe whose
 * per-cosine weight c comes from the per-material table of refracted_ms_node.
 *
 * The per-direction quantities depend on the direction's cosine alone except the spread's
 * orientation, so they are tabulated per material on REFR_NODES cosines (refracted_walk,
 * the "direction cache"; REFR_RECORD reals per interface slot) and interpolated; the
 * spread's 2×2 Jacobian J = P(φ) diag(κ∥, κ⊥) P(φ)ᵀ is applied per direction.
 */
#ifndef BRDFGEN_REFRACTED_H
#define BRDFGEN_REFRACTED_H
#include "brdfgen_real.h"
#include "covariance.h"
#include "frame.h"
#include "fresnel.h"
#include "layer_layout.h"
#include "lut_lookup.h"
#include "microfacet_ggx.h"
#include "lobe_cache.h"
#include "microfacet_interface.h"
#include "model_options.h"
#include "energy_cap.h"

/* Direction-cache nodes μ_j = j / (REFR_NODES − 1) and the record of one interface slot. */
#define REFR_NODES 256
#define REFR_T 0          /* 3 reals: t, the symmetric transmittance into the slot's medium */
#define REFR_G 3          /* 3 reals: g, the in-lobe round trips */
#define REFR_TMED 6       /* 3 reals: transmittance of the media directly above the slot */
#define REFR_R 9          /* 3 reals: the interface's reflected energy at its cosine */
#define REFR_P 12         /* 1/(2 μ_k n_k)²: invariant spread -> roughness² at the slot */
#define REFR_Q 13         /* (2 μ_below n_below)²: the slot's crossing, roughness² -> invariant */
#define REFR_KPAR 14      /* κ∥ of the slot's crossing (in the plane of incidence) */
#define REFR_KPERP 15     /* κ⊥ (across it) */
#define REFR_ISO 16       /* isotropic roughness² of the scattering media above the slot */
#define REFR_RECORD 17
/* Weight table: nodes μ_j = j / (REFR_MS_NODES − 1), per slot the balanced weights b (3
 * reals) of the first-order lobe and a (3) of the trapped-light lobe; the visible-normal
 * lattice and the inner-hemisphere rule of its integrals; the balancing iterations. */
#define REFR_MS_NODES 17
#define REFR_MS_RECORD 6
#define REFR_MS_LATTICE 32
#define REFR_MS_RULE 32
#define REFR_BALANCE_ITERATIONS 60
#define REFR_MS_MU_MIN R(1e-3)
#define REFR_MS_SIZE (REFR_MS_NODES * MAX_INTERFACES * REFR_MS_RECORD)
/* The energy cap c(w) = min(1, (1 − A_top(w)) / A_deep(w)) after the weight table, in the
 * same buffer, from two tables of upper bounds (each node the largest of it and its
 * neighbours): first REFR_CAP_FRAME reals of the top interface's frame (cos φ, sin φ,
 * α_x², α_y², ln α_y, 1 / (ln α_x − ln α_y) or 0 if isotropic), then A_top (3 reals) on
 * nodes u_i = i / (REFR_CAP_MU − 1) of u = sqrt(cos θ) (grazing light resolved) and
 * t_j = j / (REFR_CAP_T − 1) of t = (ln α(φ') − ln α_y) / (ln α_x − ln α_y), α(φ') the
 * top roughness projected on the plane of incidence (φ' in the top interface's frame: the
 * top lobe's albedo is smooth in ln α, not in φ', whose features narrow as α_y / α_x and
 * cos θ → 0), then A_deep (3 reals) on the u nodes and azimuths φ_j = π j / REFR_CAP_PHI
 * (the model is invariant under a turn by π about the normal); both bilinear, A_deep
 * periodic in φ. */
#define REFR_CAP_LATTICE 16
#define REFR_CAP_TOP_LATTICE 32
#define REFR_CAP_MU_MIN R(1e-5)
/* Relative IORs within this of 1 are no interface (docs/montecarlo.md does the same). */
#define REFR_MATCHED R(1e-6)
/* Largest spread ratio κ (a crossing spreads no more than a reflection of its roughness). */
#define REFR_KAPPA_MAX R(1.0)
/* The α range of the rendered lobes (brdfgen/conventions.py ALPHA_MIN, ALPHA_MAX). */
#define REFR_ALPHA_MIN R(1e-4)
#define REFR_ALPHA_MAX R(1.0)

/* Row of the packed stack that holds interface k (media skipped); n_layers if none. */
inline int interface_row(__global const real *layers, int n_layers, int k)
{
    int seen = 0;
    for (int l = 0; l < n_layers; ++l) {
        if ((int)layers[l * LAYER_STRIDE + LAYER_KIND] == LAYER_KIND_MEDIUM) continue;
        if (seen == k) return l;
        ++seen;
    }
    return n_layers;
}

/* Absolute IOR (channel mean) of the medium above interface k: 1 for k = 0 (air). */
inline real medium_ior_above(__global const real *layers, int n_layers, int k)
{
    if (k == 0) return R(1.0);
    __global const real *l = layers + interface_row(layers, n_layers, k - 1) * LAYER_STRIDE;
    return (l[LAYER_ETA] + l[LAYER_ETA + 1] + l[LAYER_ETA + 2]) * R(0.3333333333333333);
}

/* The direction cache's records at cosine μ (clamped to [0, 1]) for the first n_slots
 * interface slots, mixed linearly between the nodes either side, into rec (private,
 * MAX_INTERFACES · REFR_RECORD reals; the other slots are not written). */
inline void refracted_record(__global const real *cache, int n_nodes, real mu, int n_slots,
                             real *rec)
{
    real t = clamp01(mu) * (real)(n_nodes - 1);
    int j = min((int)t, n_nodes - 2);
    real w = t - (real)j;
    __global const real *a = cache + j * (MAX_INTERFACES * REFR_RECORD);
    __global const real *b = a + MAX_INTERFACES * REFR_RECORD;
    for (int i = 0; i < n_slots * REFR_RECORD; ++i) rec[i] = a[i] + (b[i] - a[i]) * w;
}

/* w (above the surface) refracted into a medium of IOR n under parallel interfaces: the
 * projected disc divided by n, cos² = ((n − 1)(n + 1) + w.z²) / n² (no cancellation at
 * grazing light; n = 1 returns w).  Returns 0 where n sin θ cannot be matched or
 * w.z ≤ 0. */
inline int refract_into(real3 w, real n, real3 *wn)
{
    real x = w.x / n, y = w.y / n;
    real z2 = ((n - R(1.0)) * (n + R(1.0)) + w.z * w.z) / (n * n);
    *wn = (real3)(x, y, sqrt(fmax(z2, R(0.0))));
    return z2 > R(0.0) && w.z > R(0.0);
}

/* The spread (roughness² covariance (a, b, c)) the rough interfaces above interface k add
 * to it along w, from w's records rec: Σ_{j<k} p_k q_j J_j Σ_j J_j + iso_k I, Σ_j the
 * crossing's slope covariance R diag(α_x², α_y²) Rᵀ, J_j = P(φ) diag(κ∥, κ⊥) P(φ)ᵀ at
 * w's azimuth φ. */
inline real3 spread_covariance(const real *rec, __global const real *layers, int n_layers,
                               int k, real3 w)
{
    real r2 = w.x * w.x + w.y * w.y;
    real inv = r2 > R(0.0) ? R(1.0) / sqrt(r2) : R(0.0);
    real cp = r2 > R(0.0) ? w.x * inv : R(1.0), sp = w.y * inv;
    const real *rk = rec + k * REFR_RECORD;
    real a = rk[REFR_ISO], b = R(0.0), c = rk[REFR_ISO];
    for (int j = 0; j < k; ++j) {
        __global const real *l = layers + interface_row(layers, n_layers, j) * LAYER_STRIDE;
        real ax = l[LAYER_ALPHA_X], ay = l[LAYER_ALPHA_Y];
        real3 sc = cov_rotated_diag(ax * ax, ay * ay, l[LAYER_COS_PHI], l[LAYER_SIN_PHI]);
        const real *rj = rec + j * REFR_RECORD;
        real kp = rj[REFR_KPAR], kq = rj[REFR_KPERP];
        real j11 = kp * cp * cp + kq * sp * sp;
        real j12 = (kp - kq) * cp * sp;
        real j22 = kp * sp * sp + kq * cp * cp;
        real m11 = j11 * (j11 * sc.x + j12 * sc.y) + j12 * (j11 * sc.y + j12 * sc.z);
        real m12 = j11 * (j12 * sc.x + j22 * sc.y) + j12 * (j12 * sc.y + j22 * sc.z);
        real m22 = j12 * (j12 * sc.x + j22 * sc.y) + j22 * (j12 * sc.y + j22 * sc.z);
        real f = rk[REFR_P] * rj[REFR_Q];
        a += f * m11;
        b += f * m12;
        c += f * m22;
    }
    return (real3)(a, b, c);
}

/* A roughness² covariance as an h-space one: h(√λ) along each principal axis. */
inline real3 spread_to_h(real3 s)
{
    real l1, l2, c, sn;
    cov_principal(s, &l1, &l2, &c, &sn);
    return cov_rotated_diag(roughness_to_variance(sqrt(l1)), roughness_to_variance(sqrt(l2)),
                            c, sn);
}

/* D G2 / (4 cos cos) of the GGX lobe of h-space covariance scale · cov_h at refracted
 * directions (α clamped to [REFR_ALPHA_MIN, REFR_ALPHA_MAX]). */
inline real refracted_lobe_dg(real3 wi_k, real3 wo_k, real3 cov_h, real scale)
{
    real l1, l2, c, s;
    cov_principal(cov_h * scale, &l1, &l2, &c, &s);
    real au = clamp(variance_to_roughness(l1), REFR_ALPHA_MIN, REFR_ALPHA_MAX);
    real av = clamp(variance_to_roughness(l2), REFR_ALPHA_MIN, REFR_ALPHA_MAX);
    real3 wm;
    return microfacet_reflection_dg(to_layer_frame(wi_k, c, s), to_layer_frame(wo_k, c, s),
                                    au, av, &wm);
}

/* Interface k for the pair (wi, wo) with records rec_i, rec_o: the refracted directions
 * (*wi_k, *wo_k), the interface's Fresnel at their half vector (*f, relative to the
 * medium above), Σ = own + spread(wi) + spread(wo) in h-space (*cov_h), the medium's IOR
 * (*n_k); returns 1 where both directions enter that medium. */
inline int refracted_lobe_terms(real3 wi, real3 wo, __global const real *layers,
                                int n_layers, int k, const real *rec_i, const real *rec_o,
                                real3 *wi_k, real3 *wo_k, real3 *f, real3 *cov_h, real *n_k)
{
    __global const real *l = layers + interface_row(layers, n_layers, k) * LAYER_STRIDE;
    real n = medium_ior_above(layers, n_layers, k);
    int ok = refract_into(wi, n, wi_k);
    ok = refract_into(wo, n, wo_k) && ok;
    real3 own = cov_rotated_diag(roughness_to_variance(l[LAYER_ALPHA_X]),
                                 roughness_to_variance(l[LAYER_ALPHA_Y]), l[LAYER_COS_PHI],
                                 l[LAYER_SIN_PHI]);
    *cov_h = own + spread_to_h(spread_covariance(rec_i, layers, n_layers, k, wi))
        + spread_to_h(spread_covariance(rec_o, layers, n_layers, k, wo));
    real inv = R(1.0) / n;
    *f = interface_fresnel_rgb(dot(*wi_k, half_vector(*wi_k, *wo_k)), layer_eta(l) * inv,
                               layer_k(l) * inv);
    *n_k = n;
    return ok;
}

/* The balanced weights (*b, *a) of interface slot k at cosine μ from the weight table
 * (REFR_MS_NODES nodes of MAX_INTERFACES · REFR_MS_RECORD reals), linear in μ. */
inline void refracted_ms_weight(__global const real *ms, real mu, int k, real3 *b, real3 *a)
{
    real t = clamp01(mu) * (real)(REFR_MS_NODES - 1);
    int j = min((int)t, REFR_MS_NODES - 2);
    real w = t - (real)j;
    __global const real *p = ms + (j * MAX_INTERFACES + k) * REFR_MS_RECORD;
    __global const real *q = p + MAX_INTERFACES * REFR_MS_RECORD;
    *b = mix((real3)(p[0], p[1], p[2]), (real3)(q[0], q[1], q[2]), w);
    *a = mix((real3)(p[3], p[4], p[5]), (real3)(q[3], q[4], q[5]), w);
}

/* The bound on the top lobe's directional albedo A_top(w) (RGB) from the cap table after
 * the weight table in ms (energy_cap.h energy_cap_top). */
inline real3 refracted_cap_top(__global const real *ms, real3 w)
{
    return energy_cap_top(ms + REFR_MS_SIZE, w);
}

/* The bound on the deeper lobes' directional albedo A_deep(w) (RGB) from the cap table
 * (energy_cap.h energy_cap_lobes). */
inline real3 refracted_cap_deep(__global const real *ms, real3 w)
{
    return energy_cap_lobes(ms + REFR_MS_SIZE, w);
}

/* The energy cap c(w) (RGB) at direction w: min(1, max(0, 1 − A_top(w)) / A_deep(w)) from
 * the two bounds (energy_cap.h energy_cap; brdfgen/reference/refracted.py
 * refracted_cap_table); 1 where the deeper lobes fit in the room the top one leaves. */
inline real3 refracted_cap(__global const real *ms, real3 w)
{
    return energy_cap(ms + REFR_MS_SIZE, w);
}

/* The deeper interfaces' part of the refracted-lobe model: for every interface k ≥ 1,
 * b(μi) b(μo) t(wi) t(wo) F D G2 / (4 cos cos n_k²) at the refracted directions and
 * (OPT_TRAPPED) a(μi) a(μo) t t F D₂ G2₂ / (…) with twice the h-space covariance, all
 * times min(c(wi), c(wo)) (refracted_cap: the directional albedo of the whole model is
 * then at most A_top + c(wi) A_deep(wi) ≤ 1, and f stays reciprocal).
 * cache: the direction cache (n_nodes nodes), ms: the weight table and the cap table; 0
 * below the horizon. */
inline real3 refracted_deeper_brdf(real3 wi, real3 wo, __global const real *layers,
                                   int n_layers, __global const real *cache, int n_nodes,
                                   __global const real *ms, int options)
{
    real3 f = (real3)(R(0.0), R(0.0), R(0.0));
    if (!(wi.z > R(0.0)) || !(wo.z > R(0.0))) return f;
    int n_if = 0;
    for (int l = 0; l < n_layers; ++l)
        n_if += (int)layers[l * LAYER_STRIDE + LAYER_KIND] != LAYER_KIND_MEDIUM;
    if (n_if < 2) return f;
    real rec_i[MAX_INTERFACES * REFR_RECORD], rec_o[MAX_INTERFACES * REFR_RECORD];
    refracted_record(cache, n_nodes, wi.z, n_if, rec_i);
    refracted_record(cache, n_nodes, wo.z, n_if, rec_o);
    for (int k = 1; k < n_if; ++k) {
        real3 b_i, a_i, b_o, a_o, wi_k, wo_k, fr, cov_h;
        real n_k;
        refracted_ms_weight(ms, wi.z, k, &b_i, &a_i);
        refracted_ms_weight(ms, wo.z, k, &b_o, &a_o);
        if (!refracted_lobe_terms(wi, wo, layers, n_layers, k, rec_i, rec_o, &wi_k, &wo_k,
                                  &fr, &cov_h, &n_k))
            continue;
        const real *ti = rec_i + k * REFR_RECORD + REFR_T, *to = rec_o + k * REFR_RECORD + REFR_T;
        real3 t = (real3)(ti[0] * to[0], ti[1] * to[1], ti[2] * to[2]) / (n_k * n_k);
        real3 lobe = b_i * b_o * t * fr * refracted_lobe_dg(wi_k, wo_k, cov_h, R(1.0));
        if (options & OPT_TRAPPED)
            lobe += a_i * a_o * t * fr * refracted_lobe_dg(wi_k, wo_k, cov_h, R(2.0));
        f += lobe;
    }
    return f * fmin(refracted_cap(ms, wi), refracted_cap(ms, wo));
}

/* f(wi, wo) of the refracted-lobe model: the exact top interface plus the deeper lobes
 * (refracted_deeper_brdf). */
inline real3 refracted_brdf(real3 wi, real3 wo, __global const real *layers, int n_layers,
                            __global const real *cache, int n_nodes,
                            __global const real *ms, int options)
{
    if (!(wi.z > R(0.0)) || !(wo.z > R(0.0))) return (real3)(R(0.0), R(0.0), R(0.0));
    return top_interface_brdf(wi, wo, layers)
        + refracted_deeper_brdf(wi, wo, layers, n_layers, cache, n_nodes, ms, options);
}

#endif
