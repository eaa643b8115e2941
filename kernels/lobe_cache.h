/* lobe_cache.h -- a stack's BRDF as a sum of anisotropic GGX lobes, and the record in
 * which the lobe cache stores one lobe.
 *
 * The layered model (layered.h) turns every interface's statistics into one GGX lobe
 * (energy e, roughness α_u, α_v along axes turned by ψ); the BRDF is
 *     f(wi, wo) = Σ_k e_k D_k G2_k / (4 cos θi cos θo)        (docs/design.md §2),
 * where, with OPT_EXACT_TOP, lobe 0 is replaced by the exact microfacet BRDF of the top
 * interface (Fresnel at the half vector), and the statistical lobes are scaled by their
 * energy cap (statistical_cap.h).  That rule is written here once: sum_lobes for
 * direction pairs (layered.h, per pair or from the cache), and first_statistical_lobe /
 * lobe_has_energy for the row kernel (table_rows.h row_sum_lobes).
 *
 * Record of one lobe (LOBE_RECORD reals): e.r, e.g, e.b, α_u, α_v, cos ψ, sin ψ, and a
 * pad that in the record of lobe 0 holds the number of lobes (read with lobe_count).  A
 * node of the cache is MAX_INTERFACES records; unused records have e = 0.
 * Twin: brdfgen/reference/lobe_cache.py (same names, same argument order).
 */
#ifndef BRDFGEN_LOBE_CACHE_H
#define BRDFGEN_LOBE_CACHE_H
#include "brdfgen_real.h"
#include "frame.h"
#include "layer_layout.h"
#include "microfacet_interface.h"
#include "model_options.h"

#define LOBE_RECORD 8
#define LOBE_ENERGY 0      /* 3 reals: e per channel */
#define LOBE_ALPHA_U 3
#define LOBE_ALPHA_V 4
#define LOBE_COS_PSI 5     /* (cos ψ, sin ψ): direction of the u axis in the surface frame */
#define LOBE_SIN_PSI 6
#define LOBE_COUNT 7       /* record 0 of a node: the number of lobes; other records: 0 */

/* One lobe: energy (RGB) and GGX roughness along axes u = (cos ψ, sin ψ, 0), v ⟂ u. */
typedef struct {
    real3 energy;
    real alpha_u, alpha_v, cos_psi, sin_psi;
} ggx_lobe;

/* The number of lobes of a node (MAX_INTERFACES records, the first one carries it). */
inline int lobe_count(__global const real *node)
{
    return (int)node[LOBE_COUNT];
}

/* The lobe stored in one record. */
inline ggx_lobe lobe_read(__global const real *rec)
{
    ggx_lobe g;
    g.energy = (real3)(rec[LOBE_ENERGY], rec[LOBE_ENERGY + 1], rec[LOBE_ENERGY + 2]);
    g.alpha_u = rec[LOBE_ALPHA_U];
    g.alpha_v = rec[LOBE_ALPHA_V];
    g.cos_psi = rec[LOBE_COS_PSI];
    g.sin_psi = rec[LOBE_SIN_PSI];
    return g;
}

/* What an unused record holds: no energy, α = 1, ψ = 0. */
inline ggx_lobe unused_lobe(void)
{
    ggx_lobe g;
    g.energy = (real3)(R(0.0), R(0.0), R(0.0));
    g.alpha_u = R(1.0);
    g.alpha_v = R(1.0);
    g.cos_psi = R(1.0);
    g.sin_psi = R(0.0);
    return g;
}

/* Store a lobe into a record; count goes into the pad (the node's lobe count for record 0,
 * else 0). */
inline void lobe_write(ggx_lobe g, real count, __global real *rec)
{
    rec[LOBE_ENERGY] = g.energy.x;
    rec[LOBE_ENERGY + 1] = g.energy.y;
    rec[LOBE_ENERGY + 2] = g.energy.z;
    rec[LOBE_ALPHA_U] = g.alpha_u;
    rec[LOBE_ALPHA_V] = g.alpha_v;
    rec[LOBE_COS_PSI] = g.cos_psi;
    rec[LOBE_SIN_PSI] = g.sin_psi;
    rec[LOBE_COUNT] = count;
}

/* Linear interpolation (1 − w) a + w b of two records' lobes; the orientation as the unit
 * vector (cos ψ, sin ψ), renormalised (both records' ψ come from the same continuous
 * eigenvector branch except at isotropy, where ψ does not matter). */
inline ggx_lobe lobe_mix(ggx_lobe a, ggx_lobe b, real w)
{
    ggx_lobe g;
    g.energy = mix(a.energy, b.energy, w);
    g.alpha_u = mix(a.alpha_u, b.alpha_u, w);
    g.alpha_v = mix(a.alpha_v, b.alpha_v, w);
    real c = mix(a.cos_psi, b.cos_psi, w), s = mix(a.sin_psi, b.sin_psi, w);
    real n2 = c * c + s * s;
    if (n2 > R(0.0)) { real inv = rsqrt(n2); c *= inv; s *= inv; } else { c = R(1.0); s = R(0.0); }
    g.cos_psi = c;
    g.sin_psi = s;
    return g;
}

/* 1 if the lobe carries energy (lobes without any are skipped). */
inline int lobe_has_energy(real3 e)
{
    return e.x + e.y + e.z > R(0.0);
}

/* The first statistical lobe that f sums: 1 when the exact top interface replaces lobe 0
 * (OPT_EXACT_TOP), else 0. */
inline int first_statistical_lobe(int options)
{
    return (options & OPT_EXACT_TOP) ? 1 : 0;
}

/* Exact microfacet reflection of the top interface alone (relative IOR = absolute: the
 * outside is air). */
inline real3 top_interface_brdf(real3 wi, real3 wo, __global const real *layers)
{
    return interface_reflection_rgb(wi, wo, layers[LAYER_ALPHA_X], layers[LAYER_ALPHA_Y],
                                    layers[LAYER_COS_PHI], layers[LAYER_SIN_PHI],
                                    layer_eta(layers), layer_k(layers));
}

/* Σ e_k D_k G2_k / (4 cos θi cos θo) of the statistical lobes among n (surface frame):
 * every lobe k ≥ first_statistical_lobe that carries energy. */
inline real3 sum_statistical_lobes(real3 wi, real3 wo, int options, const ggx_lobe *lobes,
                                   int n)
{
    real3 f = (real3)(R(0.0), R(0.0), R(0.0));
    for (int k = first_statistical_lobe(options); k < n; ++k) {
        if (!lobe_has_energy(lobes[k].energy)) continue;
        real c = lobes[k].cos_psi, s = lobes[k].sin_psi;
        real3 wm;
        f += lobes[k].energy * microfacet_reflection_dg(to_layer_frame(wi, c, s),
                                                        to_layer_frame(wo, c, s),
                                                        lobes[k].alpha_u, lobes[k].alpha_v,
                                                        &wm);
    }
    return f;
}

/* f(wi, wo) of n lobes (surface frame): the exact top lobe (OPT_EXACT_TOP) plus cap (the
 * statistical lobes' energy cap, statistical_cap.h; RGB) times sum_statistical_lobes. */
inline real3 sum_lobes(real3 wi, real3 wo, __global const real *layers, int options,
                       const ggx_lobe *lobes, int n, real3 cap)
{
    real3 f = cap * sum_statistical_lobes(wi, wo, options, lobes, n);
    if (first_statistical_lobe(options)) f = top_interface_brdf(wi, wo, layers) + f;
    return f;
}

#endif
