/* eval_brdf.cl -- entry points that evaluate a material's BRDF at arrays of direction
 * pairs, and the lobe-cache tables they read.  Work item i reads wi[i], wo[i]
 * (structure-of-arrays: PoCL does not vectorise float4 loads, docs/performance.md) and
 * writes f(wi, wo) as row i of RGB.  Inputs: unit directions in the surface frame and
 * their half vectors, as kernels/eval_pairs.cl load_pairs writes them -- except the tiled
 * refracted pair kernels, which read the caller's rows themselves (pair_rows.h); layers:
 * the packed stack (layer_layout.h).  The single interface's per-pair kernel is in
 * eval_pairs.cl.
 */
#include "brdfgen_real.h"
#include "layer_layout.h"
#include "material.h"
#include "pair_rows.h"
#include "refracted_rows.h"

/* Any material stack (material.h): the exact per-pair path (the recursion in every pair)
 * for brdfgen.evaluate's small batches and the spherical tables' checks.  Writes f as n
 * rows of RGB (f[3 i .. 3 i + 2]), the layout of the caller's (n, 3) result; h (the half
 * vectors load_pairs writes) is not read: material_brdf forms its own. */
__kernel void eval_material(__global const real *wi_x, __global const real *wi_y,
                            __global const real *wi_z, __global const real *wo_x,
                            __global const real *wo_y, __global const real *wo_z,
                            __global const real *h_x, __global const real *h_y,
                            __global const real *h_z, MATERIAL_PARAMS, __global real *f,
                            const int n)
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

/* One statistical lobe, added to (*f_r, *f_g, *f_b): energy e (RGB) times the GGX
 * D G2 / (4 cos θi cos θo) of roughness (α_u, α_v) along axes turned by ψ (cos_psi,
 * sin_psi) from the surface tangent, for surface-frame wi = (xi, yi, zi), wo = (xo, yo,
 * zo) and their half vector (hx, hy, hz) (docs/design.md §2's e_k D_k G2_k / (4 cos θi
 * cos θo)).  The per-lobe step of the layered pair kernels: it takes only the lobe's own
 * parameters, so a model with other lobes changes only where they come from.  Scalar and
 * branch-free (microfacet_ggx.h ggx_d: why); a lobe without energy adds 0. */
BRDFGEN_INLINE void lobe_brdf_xyz(real xi, real yi, real zi, real xo, real yo, real zo,
                                  real hx, real hy, real hz, real e_r, real e_g, real e_b,
                                  real alpha_u, real alpha_v, real cos_psi, real sin_psi,
                                  real *f_r, real *f_g, real *f_b)
{
    real dg = microfacet_reflection_dg_xyz(xi, yi, zi, xo, yo, zo, hx, hy, hz, alpha_u,
                                           alpha_v, cos_psi, sin_psi);
    *f_r += e_r * dg;
    *f_g += e_g * dg;
    *f_b += e_b * dg;
}

/* One lobe of the lobe cache (layered.h) added as lobe_brdf_xyz: the records ra, rb of
 * the nodes either side of μ0 mixed with weight w, the unit orientation vector mixed and
 * renormalised (as layered_brdf_cached). */
BRDFGEN_INLINE void cached_lobe_brdf(real xi, real yi, real zi, real xo, real yo, real zo,
                                     real hx, real hy, real hz, __global const real *ra,
                                     __global const real *rb, real w, real *f_r, real *f_g,
                                     real *f_b)
{
    /* lobe_cache.h lobe_mix, written out in scalars (no mix(), rsqrt() or real3) */
#define LOBE_MIX(f) (ra[f] + (rb[f] - ra[f]) * w)
    real c = LOBE_MIX(LOBE_COS_PSI), s = LOBE_MIX(LOBE_SIN_PSI);
    real n2 = c * c + s * s;
    int ok = n2 > R(0.0);
    real inv = R(1.0) / vsqrt(ok ? n2 : R(1.0));
    lobe_brdf_xyz(xi, yi, zi, xo, yo, zo, hx, hy, hz, LOBE_MIX(LOBE_ENERGY),
                  LOBE_MIX(LOBE_ENERGY + 1), LOBE_MIX(LOBE_ENERGY + 2), LOBE_MIX(LOBE_ALPHA_U),
                  LOBE_MIX(LOBE_ALPHA_V), ok ? c * inv : R(1.0), ok ? s * inv : R(0.0),
                  f_r, f_g, f_b);
#undef LOBE_MIX
}

/* f(wi, wo) of a layered stack with the recursion run in every pair (layered.h
 * layered_brdf, the same values; what brdfgen.evaluate runs below LOBE_CACHE_MIN_PAIRS),
 * from planar wi, wo and h as load_pairs writes them: the lobes rendered by lobe_brdf_xyz
 * with the half vector formed from the caller's float64 directions (see load_pairs), the
 * statistical ones times their energy cap from the table cap (statistical_cap.h).
 * Material arguments as MATERIAL_PARAMS without the cache, then the cap table. */
__kernel void eval_layered_pairs(__global const real *wi_x, __global const real *wi_y,
                                 __global const real *wi_z, __global const real *wo_x,
                                 __global const real *wo_y, __global const real *wo_z,
                                 __global const real *h_x, __global const real *h_y,
                                 __global const real *h_z, __global const real *layers,
                                 const int n_layers, __global const real *lut_fgd,
                                 __global const real *lut_tir, const int options,
                                 __global const real *cap, __global real *f, const int n)
{
    int i = get_global_id(0);
    if (i >= n) return;
    real xi = wi_x[i], yi = wi_y[i], zi = wi_z[i], xo = wo_x[i], yo = wo_y[i], zo = wo_z[i];
    real hx = h_x[i], hy = h_y[i], hz = h_z[i];
    real fr = R(0.0), fg = R(0.0), fb = R(0.0);
    if (zi > R(0.0) && zo > R(0.0)) {
        real sr = R(0.0), sg = R(0.0), sb = R(0.0);
        real mu0 = (options & OPT_HALF_VECTOR) ? fabs(xi * hx + yi * hy + zi * hz) : zo;
        layer_lobe lobes[MAX_INTERFACES];
        int n_lobes = layered_lobes(layers, n_layers, mu0, options, lut_fgd, lut_tir, lobes);
        int first = first_statistical_lobe(options);
        if (first) {
            real3 eta = layer_eta(layers), k = layer_k(layers);
            interface_reflection_rgb_xyz(xi, yi, zi, xo, yo, zo, hx, hy, hz,
                                         layers[LAYER_ALPHA_X], layers[LAYER_ALPHA_Y],
                                         layers[LAYER_COS_PHI], layers[LAYER_SIN_PHI],
                                         eta.x, eta.y, eta.z, k.x, k.y, k.z,
                                         fresnel_case(eta, k), &fr, &fg, &fb);
        }
        for (int k = first; k < n_lobes; ++k) {
            ggx_lobe g = statistical_lobe(lobes[k]);
            lobe_brdf_xyz(xi, yi, zi, xo, yo, zo, hx, hy, hz, g.energy.x, g.energy.y,
                          g.energy.z, g.alpha_u, g.alpha_v, g.cos_psi, g.sin_psi,
                          &sr, &sg, &sb);
        }
        real3 c = statistical_cap(cap, (real3)(xi, yi, zi), (real3)(xo, yo, zo));
        fr += c.x * sr;
        fg += c.y * sg;
        fb += c.z * sb;
    }
    f[3 * i] = fr;
    f[3 * i + 1] = fg;
    f[3 * i + 2] = fb;
}

/* f(wi, wo) of the refracted-lobe model (refracted.h) at n pairs given as planar arrays
 * with their half vector from the caller's float64 directions: the exact top lobe from
 * that half vector (as eval_layered_pairs renders it: float32 at grazing light keeps the
 * tilt of h, tests/test_float32_horizon.py) plus refracted_deeper_brdf.  f: n rows of
 * RGB. */
__kernel void eval_refracted_pairs(__global const real *wi_x, __global const real *wi_y,
                                   __global const real *wi_z, __global const real *wo_x,
                                   __global const real *wo_y, __global const real *wo_z,
                                   __global const real *h_x, __global const real *h_y,
                                   __global const real *h_z, MATERIAL_PARAMS,
                                   __global real *f, const int n)
{
    int i = get_global_id(0);
    if (i >= n) return;
    real xi = wi_x[i], yi = wi_y[i], zi = wi_z[i], xo = wo_x[i], yo = wo_y[i], zo = wo_z[i];
    real fr = R(0.0), fg = R(0.0), fb = R(0.0);
    if (zi > R(0.0) && zo > R(0.0)) {
        real3 eta = layer_eta(layers), k = layer_k(layers);
        interface_reflection_rgb_xyz(xi, yi, zi, xo, yo, zo, h_x[i], h_y[i], h_z[i],
                                     layers[LAYER_ALPHA_X], layers[LAYER_ALPHA_Y],
                                     layers[LAYER_COS_PHI], layers[LAYER_SIN_PHI],
                                     eta.x, eta.y, eta.z, k.x, k.y, k.z,
                                     fresnel_case(eta, k), &fr, &fg, &fb);
        real3 d = refracted_deeper_brdf((real3)(xi, yi, zi), (real3)(xo, yo, zo), layers,
                                        n_layers, lobe_cache, lobe_cache_nodes, lobe_weights,
                                        options);
        fr += d.x;
        fg += d.y;
        fb += d.z;
    }
    f[3 * i] = fr;
    f[3 * i + 1] = fg;
    f[3 * i + 2] = fb;
}

/* The exact top lobe (interface_reflection_rgb_xyz) plus the deeper lobes (dr, dg, db) of
 * the mp pairs of a tile (xi.., h..), written to (fr, fg, fb); 0 where a direction is at
 * or below the horizon.  fresnel_case is a constant at each call (no branch left in the
 * loop over the tile, which PoCL widens). */
BRDFGEN_TILE_FUNCTION
BRDFGEN_INLINE void tile_top_lobe(int mp, const real *restrict xi, const real *restrict yi,
                                  const real *restrict zi, const real *restrict xo,
                                  const real *restrict yo, const real *restrict zo,
                                  const real *restrict hx, const real *restrict hy,
                                  const real *restrict hz, real alpha_x, real alpha_y,
                                  real cos_phi, real sin_phi, real eta_r, real eta_g,
                                  real eta_b, real k_r, real k_g, real k_b, int fresnel_case,
                                  const real *restrict dr, const real *restrict dg,
                                  const real *restrict db, real *restrict fr,
                                  real *restrict fg, real *restrict fb)
{
    BRDFGEN_TILE_LOOP
    for (int j = 0; j < mp; ++j) {
        real r, g, b;
        interface_reflection_rgb_xyz(xi[j], yi[j], zi[j], xo[j], yo[j], zo[j], hx[j], hy[j],
                                     hz[j], alpha_x, alpha_y, cos_phi, sin_phi, eta_r, eta_g,
                                     eta_b, k_r, k_g, k_b, fresnel_case, &r, &g, &b);
        int above = (zi[j] > R(0.0)) & (zo[j] > R(0.0));
        fr[j] = above ? r + dr[j] : R(0.0);
        fg[j] = above ? g + dg[j] : R(0.0);
        fb[j] = above ? b + db[j] : R(0.0);
    }
}

/* The deeper lobes (refracted_rows.h refracted_tile_deeper) plus the exact top lobe
 * (tile_top_lobe) of the mp pairs of a tile (xi.., h..; mp a multiple of REFR_ROW_LANES),
 * the first m of them written as rows of RGB to f (f[3 j .. 3 j + 2]); 0 where a direction
 * is at or below the horizon.  layers .. options: MATERIAL_PARAMS' (lobe_cache_nodes,
 * lobe_weights: n_nodes, ms); tile, cap_binds: as eval_refracted_pairs_tiled_f32's.  The
 * body of the tiled pair kernels, after they have read their tile. */
BRDFGEN_TILE_FUNCTION
BRDFGEN_INLINE void tile_refracted_pairs(__global const real *layers, int n_layers,
                                         __global const real *tile, int n_nodes,
                                         __global const real *ms, int options,
                                         int cap_binds, int m, int mp,
                                         const real *restrict xi, const real *restrict yi,
                                         const real *restrict zi, const real *restrict xo,
                                         const real *restrict yo, const real *restrict zo,
                                         const real *restrict hx, const real *restrict hy,
                                         const real *restrict hz, __global real *restrict f)
{
    real dr[1][REFR_ROW_TILE], dg[1][REFR_ROW_TILE], db[1][REFR_ROW_TILE];
    real fr[REFR_ROW_TILE], fg[REFR_ROW_TILE], fb[REFR_ROW_TILE];
    /* one turn by 0: the tile as it is (row_turn_phi_h is exact for it) */
    real no_turn_c[1] = {R(1.0)}, no_turn_s[1] = {R(0.0)};
    int n_if = 0;
    for (int l = 0; l < n_layers; ++l)
        n_if += (int)layers[l * LAYER_STRIDE + LAYER_KIND] != LAYER_KIND_MEDIUM;
    if (n_if >= 2)
        refracted_tile_deeper(layers, n_layers, tile, n_nodes, ms, options, cap_binds, n_if,
                              mp, xi, yi, zi, xo, yo, zo, 1, no_turn_c, no_turn_s, dr, dg,
                              db);
    else
        BRDFGEN_TILE_LOOP
        for (int j = 0; j < mp; ++j)
            dr[0][j] = dg[0][j] = db[0][j] = R(0.0);
    real3 eta = layer_eta(layers), k = layer_k(layers);
    real ax = layers[LAYER_ALPHA_X], ay = layers[LAYER_ALPHA_Y];
    real cphi = layers[LAYER_COS_PHI], sphi = layers[LAYER_SIN_PHI];
    int fc = fresnel_case(eta, k);
    /* the case as a constant in each call: the loop over the tile keeps no branch */
    if (fc == FRESNEL_CASE_CONDUCTOR)
        tile_top_lobe(mp, xi, yi, zi, xo, yo, zo, hx, hy, hz, ax, ay, cphi, sphi, eta.x,
                      eta.y, eta.z, k.x, k.y, k.z, FRESNEL_CASE_CONDUCTOR, dr[0], dg[0],
                      db[0], fr, fg, fb);
    else if (fc == FRESNEL_CASE_DIELECTRIC)
        tile_top_lobe(mp, xi, yi, zi, xo, yo, zo, hx, hy, hz, ax, ay, cphi, sphi, eta.x,
                      eta.y, eta.z, k.x, k.y, k.z, FRESNEL_CASE_DIELECTRIC, dr[0], dg[0],
                      db[0], fr, fg, fb);
    else
        tile_top_lobe(mp, xi, yi, zi, xo, yo, zo, hx, hy, hz, ax, ay, cphi, sphi, eta.x,
                      eta.y, eta.z, k.x, k.y, k.z, FRESNEL_CASE_DIELECTRIC_RGB, dr[0],
                      dg[0], db[0], fr, fg, fb);
    BRDFGEN_TILE_LOOP
    for (int j = 0; j < m; ++j) {
        f[3 * j] = fr[j];
        f[3 * j + 1] = fg[j];
        f[3 * j + 2] = fb[j];
    }
}

/* eval_refracted_pairs for REFR_ROW_TILE pairs per work item, reading the caller's (n, 3)
 * direction rows itself: work item g takes pairs [g·REFR_ROW_TILE, (g + 1)·REFR_ROW_TILE)
 * ∩ [0, n), reads them as load_pairs does (pair_rows.h PAIR_ROW: the unit check into bad
 * and the half vector, in the input's precision IN, computed in W) into the tile's private
 * arrays -- no planar arrays written and read again -- and evaluates them by
 * tile_refracted_pairs: the exact top lobe per pair as eval_refracted_pairs renders it,
 * the deeper lobes of the tile at once by refracted_rows.h refracted_tile_deeper (the same
 * values to rounding: scalar arithmetic in loops over the tile, which PoCL widens, instead
 * of refracted.h's per-pair real3 code).  The tile is padded to a multiple of
 * REFR_ROW_LANES by repeating its last pair, so every loop over it is whole vectors; bad
 * gets the padding's flags too (the caller's bad buffer holds the global size's
 * REFR_ROW_TILE pairs an item).  wi, wo: row i at w + i·stride (stride 3, or 0 for one
 * direction for every pair); lo2, hi2: the bounds of |w|² (load_pairs'); tile: the
 * material's tile records (refracted_rows.h, from lobe_cache and lobe_weights:
 * brdfgen/refracted.py refracted_tile_records); cap_binds: 0 where the energy cap is 1 at
 * every direction (refracted_tile_deeper); f: n rows of RGB. */
#define EVAL_REFRACTED_PAIRS_TILED(NAME, IN, W, SQRT)                                        \
BRDFGEN_TILE_FUNCTION                                                                      \
__kernel void NAME(__global const IN *restrict wi, const int stride_i,                     \
                   __global const IN *restrict wo, const int stride_o,                     \
                   const W lo2, const W hi2, __global uchar *restrict bad,                 \
                   MATERIAL_PARAMS, __global const real *restrict tile,                    \
                   const int cap_binds, __global real *restrict f, const int n)            \
{                                                                                          \
    int t0 = get_global_id(0) * REFR_ROW_TILE;                                             \
    if (t0 >= n) return;                                                                   \
    int m = n - t0 < REFR_ROW_TILE ? n - t0 : REFR_ROW_TILE;                               \
    int mp = (m + REFR_ROW_LANES - 1) / REFR_ROW_LANES * REFR_ROW_LANES;                   \
    real xi[REFR_ROW_TILE], yi[REFR_ROW_TILE], zi[REFR_ROW_TILE];                          \
    real xo[REFR_ROW_TILE], yo[REFR_ROW_TILE], zo[REFR_ROW_TILE];                          \
    real hx[REFR_ROW_TILE], hy[REFR_ROW_TILE], hz[REFR_ROW_TILE];                          \
    if (m == REFR_ROW_TILE && stride_i == 3 && stride_o == 3) {                            \
        /* a whole tile of rows: a constant stride (interleaved loads, not gathers) */     \
        BRDFGEN_TILE_LOOP                                                                  \
        for (int j = 0; j < REFR_ROW_TILE; ++j)                                            \
            PAIR_ROW(W, SQRT, wi, 3, wo, 3, t0 + j, lo2, hi2, xi[j], yi[j], zi[j], xo[j],  \
                     yo[j], zo[j], hx[j], hy[j], hz[j], bad[t0 + j])                       \
    } else {                                                                               \
        BRDFGEN_TILE_LOOP                                                                  \
        for (int j = 0; j < mp; ++j) {                                                     \
            int c = t0 + (j < m ? j : m - 1);     /* padded by repeating the last pair */  \
            PAIR_ROW(W, SQRT, wi, stride_i, wo, stride_o, c, lo2, hi2, xi[j], yi[j],       \
                     zi[j], xo[j], yo[j], zo[j], hx[j], hy[j], hz[j], bad[t0 + j])         \
        }                                                                                  \
    }                                                                                      \
    tile_refracted_pairs(layers, n_layers, tile, lobe_cache_nodes, lobe_weights, options,  \
                         cap_binds, m, mp, xi, yi, zi, xo, yo, zo, hx, hy, hz,             \
                         f + 3 * t0);                                                      \
}

#if BRDFGEN_DOUBLE
EVAL_REFRACTED_PAIRS_TILED(eval_refracted_pairs_tiled_f32, float, double, SQRT_F64)
#else
EVAL_REFRACTED_PAIRS_TILED(eval_refracted_pairs_tiled_f32, float, float, SQRT_F32)
#endif
#if BRDFGEN_DOUBLE || defined(cl_khr_fp64)
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
EVAL_REFRACTED_PAIRS_TILED(eval_refracted_pairs_tiled_f64, double, double, SQRT_F64)
#endif

/* f(wi, wo) of a layered stack from its lobe cache (layered.h layered_brdf_cached, the
 * same values) at n pairs given as planar arrays; f: n rows of RGB.  The build defines
 * BRDFGEN_N_LOBES (the stack's interfaces: every lobe of the cache is rendered, so the
 * lobe loop has a fixed trip count and unrolls), BRDFGEN_FIRST_LOBE (1 with the exact top
 * lobe, rendered from the top interface's parameters given as scalars, else 0) and
 * BRDFGEN_FRESNEL_CASE (the top interface's, microfacet_interface.h); half_vector_mu0:
 * drive μ0 by |wi·h| (OPT_HALF_VECTOR), else by cos θo; cap: the statistical lobes' energy
 * cap table (statistical_cap.h statistical_cap_pair).  Vectorised across pairs like
 * eval_interface_pairs (eval_pairs.cl): scalar code, no builtin calls, selects. */
#ifdef BRDFGEN_N_LOBES
__kernel void eval_layered_cached_pairs(__global const real *restrict wi_x,
                                        __global const real *restrict wi_y,
                                        __global const real *restrict wi_z,
                                        __global const real *restrict wo_x,
                                        __global const real *restrict wo_y,
                                        __global const real *restrict wo_z,
                                        __global const real *restrict h_x,
                                        __global const real *restrict h_y,
                                        __global const real *restrict h_z,
                                        const real alpha_x, const real alpha_y,
                                        const real cos_phi, const real sin_phi,
                                        const real eta_r, const real eta_g, const real eta_b,
                                        const real k_r, const real k_g, const real k_b,
                                        const int half_vector_mu0,
                                        __global const real *restrict cache,
                                        const int n_nodes, __global const real *restrict cap,
                                        __global real *restrict f, const int n)
{
    /* i: the work-item id itself (contiguous loads from the padded planar arrays, see
     * eval_pairs.cl); the padding items store nothing */
    int i = (int)get_global_id(0);
    real xi = wi_x[i], yi = wi_y[i], zi = wi_z[i], xo = wo_x[i], yo = wo_y[i], zo = wo_z[i];
    real hx = h_x[i], hy = h_y[i], hz = h_z[i];
    real mu_h = vfabs(xi * hx + yi * hy + zi * hz);
    real t = clamp01(half_vector_mu0 ? mu_h : zo) * (real)(n_nodes - 1);
    int j = (int)t;
    j = j < n_nodes - 2 ? j : n_nodes - 2;
    real w = t - (real)j;
    __global const real *a = cache + j * (MAX_INTERFACES * LOBE_RECORD);
    __global const real *b = a + MAX_INTERFACES * LOBE_RECORD;
    real fr = R(0.0), fg = R(0.0), fb = R(0.0);
    real sr = R(0.0), sg = R(0.0), sb = R(0.0);
#if BRDFGEN_FIRST_LOBE
    interface_reflection_rgb_xyz(xi, yi, zi, xo, yo, zo, hx, hy, hz, alpha_x, alpha_y,
                                 cos_phi, sin_phi, eta_r, eta_g, eta_b, k_r, k_g, k_b,
                                 BRDFGEN_FRESNEL_CASE, &fr, &fg, &fb);
#endif
#pragma unroll
    for (int k = BRDFGEN_FIRST_LOBE; k < BRDFGEN_N_LOBES; ++k)
        cached_lobe_brdf(xi, yi, zi, xo, yo, zo, hx, hy, hz, a + k * LOBE_RECORD,
                         b + k * LOBE_RECORD, w, &sr, &sg, &sb);
    /* the statistical lobes' energy cap (statistical_cap.h), scalar and select-only */
    real cr, cg, cb;
    statistical_cap_pair(cap, xi, yi, zi, xo, yo, zo, &cr, &cg, &cb);
    fr += cr * sr;
    fg += cg * sg;
    fb += cb * sb;
    int above = (zi > R(0.0)) & (zo > R(0.0));
    if (i < n) {
        f[3 * i] = above ? fr : R(0.0);
        f[3 * i + 1] = above ? fg : R(0.0);
        f[3 * i + 2] = above ? fb : R(0.0);
    }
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
