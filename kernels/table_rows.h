/* table_rows.h -- a Rusinkiewicz table one row at a time: (θh, φh, θd) fixed, φd varying.
 *
 * Along a row the half vector h (θh, φh) and wi·h = cos θd are fixed (Rusinkiewicz 1998:
 * φd turns wi and wo about h).  Everything the model takes from h or from wi·h is
 * therefore one value per row: each lobe's D(h) in its own frame, the exact top lobe's
 * Fresnel F(wi·h), and -- in the half-vector-driven recursion (μ0 = |wi·h|, Belcour 2018
 * §6.2; the default options) -- the lobes themselves, taken from records computed at the
 * table's own cos θd samples (layered.h layered_lobe_records, no interpolation; which lobes
 * f sums: lobe_cache.h).  Only wi,
 * wo and with them Smith's G2 change along the row, so a cell costs one G2 per lobe: two
 * square roots and one division (docs/design.md §2's Σ_k e_k D_k G2_k / (4 cos θi cos θo)).
 *
 * The loops over φd are written for vectorisation across cells: scalar arithmetic, no
 * OpenCL builtin calls (vsqrt, brdfgen_real.h), selects instead of branches, contiguous
 * loads of cos φd / sin φd and contiguous stores.
 * Twin: brdfgen/reference/table_rows.py (same names, same argument order).
 */
#ifndef BRDFGEN_TABLE_ROWS_H
#define BRDFGEN_TABLE_ROWS_H
#include "brdfgen_real.h"
#include "frame.h"
#include "layer_layout.h"
#include "lobe_cache.h"
#include "microfacet_ggx.h"
#include "model_options.h"
#include "table_param.h"

/* h of a row: Rz(φh) Ry(θh) z, from the cosines and sines of θh and φh. */
inline real3 row_half_vector(real cos_theta_h, real sin_theta_h, real cos_phi_h,
                             real sin_phi_h)
{
    return (real3)(sin_theta_h * cos_phi_h, sin_theta_h * sin_phi_h, cos_theta_h);
}

/* Set the row's n cells to 0 (cells the lobes add to). */
inline void row_clear(uint n, __global real *restrict f_r, __global real *restrict f_g,
                      __global real *restrict f_b)
{
    for (uint j = 0; j < n; ++j) {
        f_r[j] = R(0.0);
        f_g[j] = R(0.0);
        f_b[j] = R(0.0);
    }
}

/* Add one lobe e · D(h) G2(wi, wo) / (4 cos θi cos θo) to the row's n cells: GGX (α_u, α_v)
 * along the lobe's axes u = (cos ψ, sin ψ, 0), v = (−sin ψ, cos ψ, 0) of the surface frame;
 * (cos θh, sin θh, cos φh, sin φh, cos θd, sin θd) the row's angles, cos_pd / sin_pd the
 * cosines and sines of its n φd samples.  Cells with wi or wo at or below the horizon get
 * 0 (as microfacet_reflection_dg); row_finish marks them. */
inline void row_add_lobe(real3 e, real alpha_u, real alpha_v, real cos_psi, real sin_psi,
                         real cos_theta_h, real sin_theta_h, real cos_phi_h, real sin_phi_h,
                         real cos_theta_d, real sin_theta_d,
                         __global const real *restrict cos_pd,
                         __global const real *restrict sin_pd, uint n,
                         __global real *restrict f_r, __global real *restrict f_g,
                         __global real *restrict f_b)
{
    real3 h = to_layer_frame(row_half_vector(cos_theta_h, sin_theta_h, cos_phi_h, sin_phi_h),
                             cos_psi, sin_psi);
    real d = R(0.25) * ggx_d(h, alpha_u, alpha_v);
    real wr = e.x * d, wg = e.y * d, wb = e.z * d;
    /* d_z terms of half_frame_to_surface (table_param.h), the same for every cell */
    real a = sin_theta_h * cos_theta_d, b = cos_theta_h * cos_theta_d;
    /* the surface-frame rotation by φh and the lobe's by ψ combined: x' = c x + s y */
    real c = cos_psi * cos_phi_h + sin_psi * sin_phi_h;   /* cos(φh − ψ) */
    real s = sin_phi_h * cos_psi - cos_phi_h * sin_psi;   /* sin(φh − ψ) */
    real au2 = alpha_u * alpha_u, av2 = alpha_v * alpha_v;
    for (uint j = 0; j < n; ++j) {
        real dx = sin_theta_d * cos_pd[j], dy = sin_theta_d * sin_pd[j];
        /* wi = Rz(φh) Ry(θh) (dx, dy, dz), wo = the same of (−dx, −dy, dz), both in the
         * lobe frame: Rz(φh − ψ) applied to the Ry(θh) images */
        real xi = cos_theta_h * dx + a, zi = b - sin_theta_h * dx;
        real xo = a - cos_theta_h * dx, zo = b + sin_theta_h * dx;
        real ui = c * xi - s * dy, vi = s * xi + c * dy;
        real uo = c * xo + s * dy, vo = s * xo - c * dy;
        real si = vsqrt(zi * zi + au2 * ui * ui + av2 * vi * vi);
        real so = vsqrt(zo * zo + au2 * uo * uo + av2 * vo * vo);
        /* G2 / (cos θi cos θo) = 2 / (zo si + zi so) (microfacet_ggx.h) */
        real g = ((zi > R(0.0)) & (zo > R(0.0))) ? R(2.0) / (zo * si + zi * so) : R(0.0);
        f_r[j] += wr * g;
        f_g[j] += wg * g;
        f_b[j] += wb * g;
    }
}

/* Add the row's statistical lobes to its n cells: every lobe of the lobe-cache node
 * `node` (records computed at this row's μ0 = cos θd) from first_statistical_lobe on that
 * carries energy (lobe_cache.h: the sum_lobes rule, one row at a time; statistical_cap.h
 * row_statistical_cap then caps them, row_add_top_lobe adds the exact top lobe). */
inline void row_sum_lobes(int options, __global const real *restrict node,
                          real cos_theta_h, real sin_theta_h, real cos_phi_h, real sin_phi_h,
                          real cos_theta_d, real sin_theta_d,
                          __global const real *restrict cos_pd,
                          __global const real *restrict sin_pd, uint n,
                          __global real *restrict f_r, __global real *restrict f_g,
                          __global real *restrict f_b)
{
    int n_lobes = lobe_count(node);
    for (int k = first_statistical_lobe(options); k < n_lobes; ++k) {
        ggx_lobe g = lobe_read(node + k * LOBE_RECORD);
        if (!lobe_has_energy(g.energy)) continue;
        row_add_lobe(g.energy, g.alpha_u, g.alpha_v, g.cos_psi, g.sin_psi, cos_theta_h,
                     sin_theta_h, cos_phi_h, sin_phi_h, cos_theta_d, sin_theta_d, cos_pd,
                     sin_pd, n, f_r, f_g, f_b);
    }
}

/* Add the exact top lobe (OPT_EXACT_TOP) to the row's n cells: the top interface's GGX
 * (layers[0]) with energy top_fresnel[0..2], its Fresnel RGB at this row's cos θd. */
inline void row_add_top_lobe(__global const real *restrict layers,
                             __global const real *restrict top_fresnel, real cos_theta_h,
                             real sin_theta_h, real cos_phi_h, real sin_phi_h,
                             real cos_theta_d, real sin_theta_d,
                             __global const real *restrict cos_pd,
                             __global const real *restrict sin_pd, uint n,
                             __global real *restrict f_r, __global real *restrict f_g,
                             __global real *restrict f_b)
{
    row_add_lobe((real3)(top_fresnel[0], top_fresnel[1], top_fresnel[2]),
                 layers[LAYER_ALPHA_X], layers[LAYER_ALPHA_Y], layers[LAYER_COS_PHI],
                 layers[LAYER_SIN_PHI], cos_theta_h, sin_theta_h, cos_phi_h, sin_phi_h,
                 cos_theta_d, sin_theta_d, cos_pd, sin_pd, n, f_r, f_g, f_b);
}

/* What the table stores (table_param.h table_value): TABLE_INVALID where wi or wo is at
 * or below the horizon, 0 where a value is not finite, else the value. */
inline void row_finish(real cos_theta_h, real sin_theta_h, real cos_theta_d, real sin_theta_d,
                       __global const real *restrict cos_pd, uint n,
                       __global real *restrict f_r, __global real *restrict f_g,
                       __global real *restrict f_b)
{
    real b = cos_theta_h * cos_theta_d;
    for (uint j = 0; j < n; ++j) {
        real dx = sin_theta_d * cos_pd[j];
        int above = (b - sin_theta_h * dx > R(0.0)) & (b + sin_theta_h * dx > R(0.0));
        real r = f_r[j], g = f_g[j], bl = f_b[j];
        /* x − x is 0 for finite x and NaN for ±inf and NaN (isfinite is a call) */
        f_r[j] = above ? (r - r == R(0.0) ? r : R(0.0)) : TABLE_INVALID;
        f_g[j] = above ? (g - g == R(0.0) ? g : R(0.0)) : TABLE_INVALID;
        f_b[j] = above ? (bl - bl == R(0.0) ? bl : R(0.0)) : TABLE_INVALID;
    }
}

#endif
