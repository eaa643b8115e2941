/* eval_brdf.cl -- entry points that evaluate a material's BRDF at arrays of direction
 * pairs, and the lobe-cache tables they read.  Work item i reads wi[i], wo[i]
 * (structure-of-arrays: PoCL does not vectorise float4 loads, docs/performance.md) and
 * writes f(wi, wo) as row i of RGB.  Inputs: unit directions in the surface frame, as
 * kernels/eval_pairs.cl load_directions writes them; layers: the packed stack
 * (layer_layout.h).  The single interface's per-pair kernel is in eval_pairs.cl.
 */
#include "brdfgen_real.h"
#include "layer_layout.h"
#include "material.h"

/* Any material stack (material.h): the exact per-pair path (the recursion in every pair)
 * for brdfgen.evaluate's small batches and the spherical tables' checks.  Writes f as n
 * rows of RGB (f[3 i .. 3 i + 2]), the layout of the caller's (n, 3) result. */
__kernel void eval_material(__global const real *wi_x, __global const real *wi_y,
                            __global const real *wi_z, __global const real *wo_x,
                            __global const real *wo_y, __global const real *wo_z,
                            MATERIAL_PARAMS, __global real *f, const int n)
{
    int i = get_global_id(0);
    if (i >= n) return;
    real3 wi = (real3)(wi_x[i], wi_y[i], wi_z[i]);
    real3 wo = (real3)(wo_x[i], wo_y[i], wo_z[i]);
    real3 v = material_brdf(wi, wo, MATERIAL_ARGS);
    f[3 * i] = v.x;
    f[3 * i + 1] = v.y;
    f[3 * i + 2] = v.z;
}

/* One statistical lobe from the lobe cache (layered.h), added to (*f_r, *f_g, *f_b): the
 * records ra, rb of the nodes either side of μ0, mixed with weight w (the unit orientation
 * vector mixed and renormalised, as layered_brdf_cached), rendered as
 * e · D G2 / (4 cos θi cos θo) in the lobe's principal frame, for surface-frame wi =
 * (xi, yi, zi), wo = (xo, yo, zo).  The per-lobe step of eval_layered_cached_pairs: it
 * takes only the lobe's own parameters, so a model with other lobes needs only other
 * records.  Scalar and branch-free (microfacet_ggx.h ggx_d: why). */
BRDFGEN_INLINE void cached_lobe_brdf(real xi, real yi, real zi, real xo, real yo, real zo,
                                     __global const real *ra, __global const real *rb, real w,
                                     real *f_r, real *f_g, real *f_b)
{
    real au = ra[3] + (rb[3] - ra[3]) * w, av = ra[4] + (rb[4] - ra[4]) * w;
    real c = ra[5] + (rb[5] - ra[5]) * w, s = ra[6] + (rb[6] - ra[6]) * w;
    real n2 = c * c + s * s;
    int ok = n2 > R(0.0);
    real inv = R(1.0) / vsqrt(ok ? n2 : R(1.0));
    c = ok ? c * inv : R(1.0);
    s = ok ? s * inv : R(0.0);
    real hx, hy, hz;
    real dg = microfacet_reflection_dg_xyz(xi, yi, zi, xo, yo, zo, au, av, c, s, &hx, &hy, &hz);
    /* a lobe without energy adds 0 (dg is finite) */
    *f_r += (ra[0] + (rb[0] - ra[0]) * w) * dg;
    *f_g += (ra[1] + (rb[1] - ra[1]) * w) * dg;
    *f_b += (ra[2] + (rb[2] - ra[2]) * w) * dg;
}

/* f(wi, wo) of a layered stack from its lobe cache (layered.h layered_brdf_cached, the
 * same values) at n pairs given as planar arrays; f: n rows of RGB.  The build defines
 * BRDFGEN_N_LOBES (the stack's interfaces: every lobe of the cache is rendered, so the
 * lobe loop has a fixed trip count and unrolls), BRDFGEN_FIRST_LOBE (1 with the exact top
 * lobe, rendered from the top interface's parameters given as scalars, else 0) and
 * BRDFGEN_FRESNEL_CASE (the top interface's, microfacet_interface.h); half_vector_mu0:
 * drive μ0 by |wi·h| (OPT_HALF_VECTOR), else by cos θo.  Vectorised across pairs like
 * eval_interface_pairs (eval_pairs.cl): scalar code, no builtin calls, selects. */
#ifdef BRDFGEN_N_LOBES
__kernel void eval_layered_cached_pairs(__global const real *restrict wi_x,
                                        __global const real *restrict wi_y,
                                        __global const real *restrict wi_z,
                                        __global const real *restrict wo_x,
                                        __global const real *restrict wo_y,
                                        __global const real *restrict wo_z,
                                        const real alpha_x, const real alpha_y,
                                        const real cos_phi, const real sin_phi,
                                        const real eta_r, const real eta_g, const real eta_b,
                                        const real k_r, const real k_g, const real k_b,
                                        const int half_vector_mu0,
                                        __global const real *restrict cache,
                                        const int n_nodes, __global real *restrict f,
                                        const int n)
{
    int i = (int)get_global_id(0);
    i = i < n ? i : n - 1;
    real xi = wi_x[i], yi = wi_y[i], zi = wi_z[i], xo = wo_x[i], yo = wo_y[i], zo = wo_z[i];
    /* μ0 = |wi·h| = sqrt((1 + wi·wo) / 2) for unit directions (h = (wi + wo)/|wi + wo|) */
    real mu_h = vsqrt(vfmax(R(0.5) * (R(1.0) + xi * xo + yi * yo + zi * zo), R(0.0)));
    real t = clamp01(half_vector_mu0 ? mu_h : zo) * (real)(n_nodes - 1);
    int j = (int)t;
    j = j < n_nodes - 2 ? j : n_nodes - 2;
    real w = t - (real)j;
    __global const real *a = cache + j * (MAX_INTERFACES * LOBE_RECORD);
    __global const real *b = a + MAX_INTERFACES * LOBE_RECORD;
    real fr = R(0.0), fg = R(0.0), fb = R(0.0);
#if BRDFGEN_FIRST_LOBE
    interface_reflection_rgb_xyz(xi, yi, zi, xo, yo, zo, alpha_x, alpha_y, cos_phi, sin_phi,
                                 eta_r, eta_g, eta_b, k_r, k_g, k_b, BRDFGEN_FRESNEL_CASE,
                                 &fr, &fg, &fb);
#endif
#pragma unroll
    for (int k = BRDFGEN_FIRST_LOBE; k < BRDFGEN_N_LOBES; ++k)
        cached_lobe_brdf(xi, yi, zi, xo, yo, zo, a + k * LOBE_RECORD, b + k * LOBE_RECORD, w,
                         &fr, &fg, &fb);
    int above = (zi > R(0.0)) & (zo > R(0.0));
    f[3 * i] = above ? fr : R(0.0);
    f[3 * i + 1] = above ? fg : R(0.0);
    f[3 * i + 2] = above ? fb : R(0.0);
}
#endif

/* Lobe cache of layered.h: records of every lobe at μ0_j = j/(n_nodes − 1). */
__kernel void layered_lobe_table(__global const real *layers, const int n_layers,
                                 __global const real *lut_fgd, __global const real *lut_tir,
                                 const int options, const int n_nodes, __global real *records)
{
    int j = get_global_id(0);
    if (j >= n_nodes) return;
    real mu0 = (real)j / (real)(n_nodes - 1);
    layered_lobe_records(layers, n_layers, mu0, options, lut_fgd, lut_tir,
                         records + j * (MAX_INTERFACES * LOBE_RECORD));
}

/* Lobe records of layered.h at given cosines μ0_j (the θd samples of a table whose rows
 * are baked by bake_table_rows). */
__kernel void layered_lobe_records_at(__global const real *layers, const int n_layers,
                                      __global const real *lut_fgd,
                                      __global const real *lut_tir, const int options,
                                      __global const real *mu0, const int n,
                                      __global real *records)
{
    int j = get_global_id(0);
    if (j >= n) return;
    layered_lobe_records(layers, n_layers, mu0[j], options, lut_fgd, lut_tir,
                         records + j * (MAX_INTERFACES * LOBE_RECORD));
}

/* Fresnel RGB of the top interface at cosines c_j to the microfacet normal (the θd
 * samples of a table baked by bake_table_rows): out[3 j .. 3 j + 2]. */
__kernel void interface_fresnel_at(__global const real *layers, __global const real *c,
                                   const int n, __global real *out)
{
    int j = get_global_id(0);
    if (j >= n) return;
    real3 f = interface_fresnel_rgb(c[j], layer_eta(layers), layer_k(layers));
    out[3 * j] = f.x;
    out[3 * j + 1] = f.y;
    out[3 * j + 2] = f.z;
}
