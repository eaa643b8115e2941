/* statistical_cap.h -- the energy cap of the statistical lobes (layered.h): their part of
 * f scaled so that no stack reflects more light than it receives (issue 13's hard
 * requirement; docs/accuracy.md "Energy and limits").
 *
 * The statistical lobes' energies follow |wi·h| or the view, not the light that enters
 * the coat: at grazing light through a smooth coat the base lobe carries more than the
 * coat lets through (the coat 1.5 α 0.01 over k = 1000 α 0.3: 0.61 against 0.24,
 * albedo 1.36 at 89° under PAPER_DEFAULTS).  As for the refracted lobes (refracted.h
 * refracted_deeper_brdf),
 *
 *   f = f_top + min(c(wi), c(wo)) · Σ_statistical lobes,
 *   c(w) = min(1, max(0, 1 − A_top(w)) / A_stat(w)),
 *
 * A_top the exact top lobe's directional albedo (0 without OPT_EXACT_TOP: then every
 * lobe is capped), A_stat an upper bound of the statistical lobes' albedo at w: ∫ f cos θo
 * dωo ≤ A_top(wi) + c(wi) A_stat(wi) ≤ 1, and min(c(wi), c(wo)) keeps f reciprocal where
 * the lobes are.  The table is an energy_cap.h table over directions in the top
 * interface's frame (its frame entry the identity; the A_top bound over (√cos θ,
 * log-roughness azimuth), the A_stat bound over (√cos θ, φ)), then the cosine
 * STAT_CAP_THRESHOLD above which c = 1 in every direction (the bounds of every node row
 * above it sum to at most 1), which lets the row kernel skip whole rows, and the top
 * interface's (cos φ, sin φ).  brdfgen/statistical_cap.py statistical_cap_table builds it
 * (per material, float64).  The vectorised loops (the row kernel, the cached pair
 * kernel) read it through statistical_cap_pair (statistical_cap_rgb: refracted_rows.h
 * energy_cap_rgb, energy_cap in scalars).  Twin: brdfgen/reference/statistical_cap.py.
 */
#ifndef BRDFGEN_STATISTICAL_CAP_H
#define BRDFGEN_STATISTICAL_CAP_H
#include "brdfgen_real.h"
#include "energy_cap.h"
#include "refracted_rows.h"

/* Offsets of the threshold cosine and of the top interface's (cos φ, sin φ) in the table,
 * and the table's size in reals. */
#define STAT_CAP_THRESHOLD (REFR_CAP_SIZE)
#define STAT_CAP_FRAME (REFR_CAP_SIZE + 1)
#define STAT_CAP_SIZE (REFR_CAP_SIZE + 3)
/* Visible normals per axis and quadrature component of A_stat's quadrature, and the
 * relative margin on it (measured against 64²: docs/accuracy.md "Energy and limits"). */
#define STAT_CAP_LATTICE 16
#define STAT_CAP_MARGIN R(0.05)

/* min(c(wi), c(wo)) (RGB) of the pair from the table cap: exactly 1 where both cosines
 * are at least the table's threshold, else energy_cap.h energy_cap at both, in the top
 * interface's frame (the table's azimuths are that frame's, so that turning every layer
 * turns f). */
inline real3 statistical_cap(__global const real *cap, real3 wi, real3 wo)
{
    real thr = cap[STAT_CAP_THRESHOLD];
    if (wi.z >= thr && wo.z >= thr) return (real3)(R(1.0), R(1.0), R(1.0));
    real c = cap[STAT_CAP_FRAME], s = cap[STAT_CAP_FRAME + 1];
    return fmin(energy_cap(cap, to_layer_frame(wi, c, s)),
                energy_cap(cap, to_layer_frame(wo, c, s)));
}

/* energy_cap.h energy_cap of the table (RGB into *c_r, *c_g, *c_b) at direction (x, y, z)
 * turned into the top interface's frame: refracted_rows.h energy_cap_rgb, the scalar form
 * for the loops PoCL vectorises. */
BRDFGEN_INLINE void statistical_cap_rgb(__global const real *cap, real x, real y, real z,
                                        real *c_r, real *c_g, real *c_b)
{
    /* into the top interface's frame (statistical_cap) */
    real fc = cap[STAT_CAP_FRAME], fs = cap[STAT_CAP_FRAME + 1];
    energy_cap_rgb(cap, fc * x + fs * y, -fs * x + fc * y, z, c_r, c_g, c_b);
}

/* statistical_cap for surface-frame wi = (xi, yi, zi), wo = (xo, yo, zo) (RGB into *c_r,
 * *c_g, *c_b) by statistical_cap_rgb, for the loops PoCL vectorises. */
BRDFGEN_INLINE void statistical_cap_pair(__global const real *cap, real xi, real yi, real zi,
                                         real xo, real yo, real zo, real *c_r, real *c_g,
                                         real *c_b)
{
    real thr = cap[STAT_CAP_THRESHOLD];
    real ir, ig, ib, or_, og, ob;
    statistical_cap_rgb(cap, xi, yi, zi, &ir, &ig, &ib);
    statistical_cap_rgb(cap, xo, yo, zo, &or_, &og, &ob);
    int one = (zi >= thr) & (zo >= thr);
    *c_r = one ? R(1.0) : vfmin(ir, or_);
    *c_g = one ? R(1.0) : vfmin(ig, og);
    *c_b = one ? R(1.0) : vfmin(ib, ob);
}

/* Cells of a row whose caps row_statistical_cap looks up together (a private index list). */
#define STAT_CAP_ROW_BLOCK 32

/* The statistical lobes a row's n cells hold (f_r, f_g, f_b; table_rows.h row_sum_lobes)
 * times statistical_cap of each cell's pair (row_cell_directions), on the cells with both
 * directions above the surface (the others hold 0, row_finish marks them); nothing to do
 * on a row whose lowest cosine, cos(θh + θd), is at least the threshold (c = 1 on all its
 * cells).  The lookups cost more than the rest of a cell, and most cells of such a row
 * have c = 1: per block of STAT_CAP_ROW_BLOCK cells the ones with a direction below the
 * threshold are listed (branch-free), their lower direction is looked up, and the other
 * one only where it is below the threshold too (above it, c = 1 exactly: the table's
 * bounds leave room in every direction there, statistical_cap_threshold). */
inline void row_statistical_cap(__global const real *cap, real cos_theta_h, real sin_theta_h,
                                real cos_phi_h, real sin_phi_h, real cos_theta_d,
                                real sin_theta_d, __global const real *restrict cos_pd,
                                __global const real *restrict sin_pd, uint n,
                                __global real *restrict f_r, __global real *restrict f_g,
                                __global real *restrict f_b)
{
    real thr = cap[STAT_CAP_THRESHOLD];
    if (cos_theta_h * cos_theta_d - sin_theta_h * sin_theta_d >= thr) return;
    real b = cos_theta_h * cos_theta_d, a = sin_theta_h * sin_theta_d;
    for (uint j0 = 0; j0 < n; j0 += STAT_CAP_ROW_BLOCK) {
        uint end = j0 + STAT_CAP_ROW_BLOCK < n ? j0 + STAT_CAP_ROW_BLOCK : n;
        uint list[STAT_CAP_ROW_BLOCK];
        int both[STAT_CAP_ROW_BLOCK];
        real c_r[STAT_CAP_ROW_BLOCK], c_g[STAT_CAP_ROW_BLOCK], c_b[STAT_CAP_ROW_BLOCK];
        int m = 0, m2 = 0;
        for (uint j = j0; j < end; ++j) {
            /* zi, zo of row_cell_directions */
            real zi = b - a * cos_pd[j], zo = b + a * cos_pd[j];
            list[m] = j;
            m += (zi > R(0.0)) & (zo > R(0.0)) & !((zi >= thr) & (zo >= thr));
        }
        /* the lower direction of every listed cell */
        for (int q = 0; q < m; ++q) {
            uint j = list[q];
            real xi, yi, zi, xo, yo, zo;
            row_cell_directions(cos_theta_h, sin_theta_h, cos_phi_h, sin_phi_h, cos_theta_d,
                                sin_theta_d, cos_pd[j], sin_pd[j], &xi, &yi, &zi, &xo, &yo,
                                &zo);
            int lo_i = zi < zo;
            statistical_cap_rgb(cap, lo_i ? xi : xo, lo_i ? yi : yo, lo_i ? zi : zo, &c_r[q],
                                &c_g[q], &c_b[q]);
            both[m2] = q;
            m2 += (zi < thr) & (zo < thr);
        }
        /* the higher one where it is below the threshold as well */
        for (int p = 0; p < m2; ++p) {
            int q = both[p];
            uint j = list[q];
            real xi, yi, zi, xo, yo, zo, hr, hg, hb;
            row_cell_directions(cos_theta_h, sin_theta_h, cos_phi_h, sin_phi_h, cos_theta_d,
                                sin_theta_d, cos_pd[j], sin_pd[j], &xi, &yi, &zi, &xo, &yo,
                                &zo);
            int hi_i = zi >= zo;
            statistical_cap_rgb(cap, hi_i ? xi : xo, hi_i ? yi : yo, hi_i ? zi : zo, &hr, &hg,
                                &hb);
            c_r[q] = vfmin(c_r[q], hr);
            c_g[q] = vfmin(c_g[q], hg);
            c_b[q] = vfmin(c_b[q], hb);
        }
        for (int q = 0; q < m; ++q) {
            uint j = list[q];
            f_r[j] *= c_r[q];
            f_g[j] *= c_g[q];
            f_b[j] *= c_b[q];
        }
    }
}

#endif
