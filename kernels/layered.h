/* layered.h -- the statistical layered model: Belcour 2018's adding-doubling on energy and
 * variance, with 2x2 covariances per lobe after Yamaguchi, Tokuyoshi, Yatagawa & Morishima
 * 2019 (docs/model.md §1.5 step by step, §1.8 media, §2.3-2.4 matrix form).
 *
 * State of "everything above the current layer": reflectances R↓ (seen from the top) and
 * R↑ (seen from below), transmittances T↓, T↑ (RGB); their covariances in h-space; the
 * cumulative Jacobians J0i, Ji0; the propagated cosine μ of the central path.  Lobe k =
 * paths that reach interface k and go no deeper; lobe_cache.h sums them into f.
 * Twin: brdfgen/reference/layered.py.
 */
#ifndef BRDFGEN_LAYERED_H
#define BRDFGEN_LAYERED_H
#include "brdfgen_real.h"
#include "covariance.h"
#include "frame.h"
#include "fresnel.h"
#include "layer_layout.h"
#include "lobe_cache.h"
#include "lut_lookup.h"
#include "microfacet_interface.h"
#include "model_options.h"
#include "statistical_cap.h"

/* Lower bound of the propagated cosine (HDRP ComputeAdding): d/μ and J stay finite. */
#define MU_MIN R(1e-4)

typedef struct {
    real3 energy;       /* e_k, RGB */
    real3 cov;          /* (a, b, c) in h-space, surface frame, top-medium units */
} layer_lobe;

inline real avg3(real3 x) { return (x.x + x.y + x.z) * R(0.3333333333333333); }

/* μ0 driving the recursion: cos θo of the viewer, or |wi·h| (reciprocal variant). */
inline real recursion_cosine(real3 wi, real3 wo, int options)
{
    if (options & OPT_HALF_VECTOR) return fabs(dot(wi, half_vector(wi, wo)));
    return wo.z;
}

/* (s↓, s↑) of docs/model.md §1.4; eta = η_below/η_above, mu/mu_t the cosines above/below. */
inline real2 transmitted_roughness_scale(real eta, real mu, real mu_t, int options)
{
    if (options & OPT_S_ANGULAR) {
        if (!(mu_t > R(0.0))) return (real2)(R(0.0), R(0.0));
        return (real2)(R(0.5) * fabs(eta * mu_t - mu) / (eta * mu_t),
                       R(0.5) * fabs(mu / eta - mu_t) / (mu / eta));
    }
    real s = R(0.5) * fabs(eta - R(1.0));
    return (real2)(s / eta, s);
}

/* (1 + σs d/μ) exp(−(σa + σs) d/μ) per channel (docs/model.md §1.3, §1.8). */
inline real3 medium_transmittance(real thickness, real3 sigma_a, real sigma_s, real mu)
{
    real path = thickness / mu;
    return (R(1.0) + sigma_s * path) * exp(-(sigma_a + sigma_s) * path);
}

/* Reflected energy per channel at cosine μ: exact Fresnel, or FGD(μ, α_eff, η, κ). */
inline real3 interface_energy(real mu, real3 eta, real3 k, real alpha_eff, int options,
                              __global const real *lut_fgd)
{
    if ((options & OPT_ENERGY_MASK) == OPT_ENERGY_FRESNEL)
        return interface_fresnel_rgb(mu, eta, k);
    return (real3)(lut_lookup4(lut_fgd, mu, alpha_eff, eta.x, k.x),
                   lut_lookup4(lut_fgd, mu, alpha_eff, eta.y, k.y),
                   lut_lookup4(lut_fgd, mu, alpha_eff, eta.z, k.z));
}

/* The recursion for one cosine μ0; writes one lobe per interface, returns their count. */
inline int layered_lobes(__global const real *layers, int n_layers, real mu0, int options,
                         __global const real *lut_fgd, __global const real *lut_tir,
                         layer_lobe *lobes)
{
    const real3 zero3 = (real3)(R(0.0), R(0.0), R(0.0));
    real3 r_dn = zero3, t_dn = (real3)(R(1.0), R(1.0), R(1.0)), r_up = zero3, t_up = t_dn;
    real3 s_rdn = zero3, s_tdn = zero3, s_rup = zero3, s_tup = zero3;
    real j0i = R(1.0), ji0 = R(1.0);
    real mu = fmax(mu0, MU_MIN);
    real eta_above = R(1.0);
    real eta_exit = R(-1.0);   /* η_above/η_below of the last dielectric; < 0: none yet */
    int n_lobes = 0;
    for (int l = 0; l < n_layers && n_lobes < MAX_INTERFACES; ++l) {
        __global const real *layer = layers + l * LAYER_STRIDE;
        int kind = (int)layer[LAYER_KIND];
        real3 r, rr_up, tt_dn, tt_up, sig_r, sig_tdn, sig_tup;
        real j_dn = R(1.0), mu_t = mu, eta_s = R(1.0);
        int is_interface = kind != LAYER_KIND_MEDIUM;
        if (!is_interface) {
            real3 tau = medium_transmittance(layer[LAYER_THICKNESS], layer_sigma_a(layer),
                                             layer[LAYER_SIGMA_S], mu);
            real var = layer[LAYER_SIGMA_S] > R(0.0) ? hg_variance(layer[LAYER_HG_G]) : R(0.0);
            r = zero3; rr_up = zero3; tt_dn = tau; tt_up = tau;
            sig_r = zero3; sig_tdn = (real3)(var, R(0.0), var); sig_tup = sig_tdn;
        } else {
            int conductor = kind == LAYER_KIND_CONDUCTOR;
            real inv_above = R(1.0) / eta_above;
            real3 eta = layer_eta(layer) * inv_above;
            real3 k = layer_k(layer) * inv_above;
            eta_s = avg3(eta);
            /* Snell on the central path: cos²θt = (η² − 1 + μ²)/η², so that an
             * index-matched layer (η = 1) passes μ through exactly even at grazing angles */
            real cos2_t_eta2 = eta_s * eta_s - R(1.0) + mu * mu;
            int transmissive = cos2_t_eta2 > R(0.0) && !conductor;
            mu_t = transmissive ? sqrt(cos2_t_eta2) / eta_s : R(1.0);
            real cphi = layer[LAYER_COS_PHI], sphi = layer[LAYER_SIN_PHI];
            real ax = layer[LAYER_ALPHA_X], ay = layer[LAYER_ALPHA_Y];
            sig_r = cov_rotated_diag(roughness_to_variance(ax), roughness_to_variance(ay),
                                     cphi, sphi);
            sig_tdn = zero3;
            sig_tup = zero3;
            if (transmissive) {
                real2 s = transmitted_roughness_scale(eta_s, mu, mu_t, options);
                sig_tdn = cov_rotated_diag(roughness_to_variance(s.x * ax),
                                           roughness_to_variance(s.x * ay), cphi, sphi);
                sig_tup = cov_rotated_diag(roughness_to_variance(s.y * ax),
                                           roughness_to_variance(s.y * ay), cphi, sphi);
                j_dn = eta_s * mu_t / mu;
            }
            /* the incident beam already carries the spread accumulated above (§1.5 step 3);
             * the isotropic FGD is read at the mean of the two principal variances */
            real alpha_eff = variance_to_roughness(
                R(0.5) * (s_tdn.x + s_tdn.z + sig_r.x + sig_r.z));
            r = interface_energy(mu, eta, k, alpha_eff, options, lut_fgd);
            real3 t = conductor ? zero3 : (real3)(R(1.0), R(1.0), R(1.0)) - r;
            rr_up = transmissive ? r : zero3;
            tt_dn = transmissive ? t : zero3;
            tt_up = tt_dn;
            if ((options & OPT_ENERGY_MASK) == OPT_ENERGY_FGD_TIR && eta_exit > R(0.0)) {
                /* the part of an upward lobe that the interface above reflects totally is
                 * moved from T↑ into R↑ (§1.5 step 4, with the coat's own ratio, §1.7) */
                real tau = lut_lookup3(lut_tir, mu, alpha_eff, eta_exit);
                r_up = clamp(r_up + (R(1.0) - tau) * t_up, R(0.0), R(1.0));
                t_up = tau * t_up;
            }
        }
        real j_up = R(1.0) / j_dn;
        /* §1.5 steps 5-8 */
        real3 d = (real3)(R(1.0), R(1.0), R(1.0)) - r_up * r;
        int valid = avg3(d) > R(0.0);
        real3 dd = valid ? d : (real3)(R(1.0), R(1.0), R(1.0));
        real3 m_r = valid ? t_dn * r * t_up / dd : zero3;
        real3 m_ri = valid ? tt_up * r_up * tt_dn / dd : zero3;
        real m = valid ? avg3(r_up * r / dd) : R(0.0);
        real3 v_k = s_tup + j0i * (s_tdn + sig_r + m * (sig_r + s_rup));
        real3 new_r_dn = r_dn + m_r;
        real3 new_t_dn = valid ? t_dn * tt_dn / dd : zero3;
        real3 new_r_up = rr_up + m_ri;
        real3 new_t_up = valid ? tt_up * t_up / dd : zero3;
        real a_new_rdn = avg3(new_r_dn), a_new_rup = avg3(new_r_up);
        real3 new_s_rdn = a_new_rdn > R(0.0)
            ? (avg3(r_dn) * s_rdn + avg3(m_r) * v_k) / a_new_rdn : zero3;
        real3 new_s_rup = a_new_rup > R(0.0)
            ? (avg3(rr_up) * sig_r + avg3(m_ri) * (sig_tdn + j_dn * (sig_tup + s_rup
               + m * (sig_r + s_rup)))) / a_new_rup : zero3;
        real3 new_s_tdn = j_dn * s_tdn + sig_tdn + j_dn * (sig_r + s_rup) * m;
        real3 new_s_tup = ji0 * sig_tup + s_tup + ji0 * (sig_r + s_rup) * m;
        if (is_interface) {
            int ok = avg3(m_r) > R(0.0);
            lobes[n_lobes].energy = ok ? m_r : zero3;
            lobes[n_lobes].cov = ok ? v_k : zero3;
            ++n_lobes;
            eta_exit = R(1.0) / eta_s;
            if (kind != LAYER_KIND_CONDUCTOR) eta_above = layer[LAYER_ETA];
        }
        r_dn = new_r_dn; t_dn = new_t_dn; r_up = new_r_up; t_up = new_t_up;
        s_rdn = new_s_rdn; s_tdn = new_s_tdn; s_rup = new_s_rup; s_tup = new_s_tup;
        mu = fmax(mu_t, MU_MIN);
        j0i *= j_dn;
        ji0 *= j_up;
    }
    return n_lobes;
}

/* Covariance → (α_u, α_v) along the principal axes (clamped to [1e-4, 1]) and the u axis
 * direction (cos ψ, sin ψ), as a real4 (α_u, α_v, cos ψ, sin ψ). */
inline real4 lobe_to_ggx(real3 cov)
{
    real lmax, lmin, c, s;
    cov_principal(cov, &lmax, &lmin, &c, &s);
    real au = clamp(variance_to_roughness(lmax), R(1e-4), R(1.0));
    real av = clamp(variance_to_roughness(lmin), R(1e-4), R(1.0));
    return (real4)(au, av, c, s);
}

/* Lobe k of the recursion as a GGX lobe (lobe_cache.h): its energy and lobe_to_ggx. */
inline ggx_lobe statistical_lobe(layer_lobe l)
{
    real4 a = lobe_to_ggx(l.cov);
    ggx_lobe g;
    g.energy = l.energy;
    g.alpha_u = a.x;
    g.alpha_v = a.y;
    g.cos_psi = a.z;
    g.sin_psi = a.w;
    return g;
}

/* f(wi, wo) of the stack: Σ_k e_k D_k G2_k / (4 cos θi cos θo) (docs/design.md §2), the
 * lobes from the recursion at this pair's μ0, the statistical ones times their energy cap
 * from the table cap (statistical_cap.h; lobe_cache.h sum_lobes). */
inline real3 layered_brdf(real3 wi, real3 wo, __global const real *layers, int n_layers,
                          __global const real *lut_fgd, __global const real *lut_tir,
                          int options, __global const real *cap)
{
    if (!(wi.z > R(0.0)) || !(wo.z > R(0.0))) return (real3)(R(0.0), R(0.0), R(0.0));
    layer_lobe lobes[MAX_INTERFACES];
    int n = layered_lobes(layers, n_layers, recursion_cosine(wi, wo, options), options,
                          lut_fgd, lut_tir, lobes);
    ggx_lobe g[MAX_INTERFACES];
    for (int k = first_statistical_lobe(options); k < n; ++k) g[k] = statistical_lobe(lobes[k]);
    return sum_lobes(wi, wo, layers, options, g, n, statistical_cap(cap, wi, wo));
}

/* ---- Lobe cache ------------------------------------------------------------------
 * The recursion depends on the directions only through the scalar μ0 (cos θo in view
 * mode, |wi·h| in half mode; the layer rotations enter the covariances, not μ0), so the
 * lobes are a function of one variable.  Tables evaluate millions of pairs: they tabulate
 * the lobes once on n nodes μ0_j = j/(n − 1) (kernel layered_lobe_table in eval_brdf.cl;
 * records of lobe_cache.h) and interpolate linearly in μ0, leaving per pair only
 * n_lobes × (D, G2).  The interpolation error is measured by the accuracy benchmark
 * (tests bound it). */

/* Write the records of all MAX_INTERFACES lobe slots for one μ0 (unused slots: e = 0,
 * α = 1, ψ = 0); record 0 carries the lobe count. */
inline void layered_lobe_records(__global const real *layers, int n_layers, real mu0,
                                 int options, __global const real *lut_fgd,
                                 __global const real *lut_tir, __global real *node)
{
    layer_lobe lobes[MAX_INTERFACES];
    int n = layered_lobes(layers, n_layers, mu0, options, lut_fgd, lut_tir, lobes);
    for (int k = 0; k < MAX_INTERFACES; ++k)
        lobe_write(k < n ? statistical_lobe(lobes[k]) : unused_lobe(),
                   k == 0 ? (real)n : R(0.0), node + k * LOBE_RECORD);
}

/* f(wi, wo) from the lobe cache (n_nodes ≥ 2 nodes of MAX_INTERFACES records each): the
 * lobes of the two nodes around this pair's μ0, interpolated (lobe_mix), summed, the
 * statistical ones times their energy cap (as layered_brdf). */
inline real3 layered_brdf_cached(real3 wi, real3 wo, __global const real *layers,
                                 int options, __global const real *cache, int n_nodes,
                                 __global const real *cap)
{
    if (!(wi.z > R(0.0)) || !(wo.z > R(0.0))) return (real3)(R(0.0), R(0.0), R(0.0));
    real t = clamp01(recursion_cosine(wi, wo, options)) * (real)(n_nodes - 1);
    int j = min((int)t, n_nodes - 2);
    real w = t - (real)j;
    __global const real *a = cache + j * (MAX_INTERFACES * LOBE_RECORD);
    __global const real *b = a + MAX_INTERFACES * LOBE_RECORD;
    int n = lobe_count(a);
    ggx_lobe g[MAX_INTERFACES];
    for (int k = first_statistical_lobe(options); k < n; ++k)
        g[k] = lobe_mix(lobe_read(a + k * LOBE_RECORD), lobe_read(b + k * LOBE_RECORD), w);
    return sum_lobes(wi, wo, layers, options, g, n, statistical_cap(cap, wi, wo));
}

#endif
