/* bake_table.cl -- entry points of the dense-table baker (brdfgen/tables/bake.py; which
 * one bakes a table: brdfgen/tables/kernel.py).
 *
 * bake_table, the per-cell evaluation: work item g handles table cell start + g: it
 * rebuilds the cell's direction pair from the per-axis cos/sin table (table_param.h, no
 * trig per cell), calls the material's one device function material_brdf (material.h) and
 * writes the three channels to planar output arrays -- the planes of the chunk, ready to
 * be written at their file offsets.
 * bake_table_rows, the row evaluation: work item g handles one Rusinkiewicz row
 * (table_rows.h), the same planes; bake_table_refracted_rows the same for the refracted
 * lobes (refracted_rows.h).
 */
#include "brdfgen_real.h"
#include "material.h"
#include "table_param.h"
#include "table_rows.h"
#include "refracted_rows.h"
#include "statistical_cap.h"

/* f of cells [start, start + n) of a table with logical sizes n0..n3 (table_param.h). */
__kernel void bake_table(const uint start, const int n, const int param,
                         const uint n0, const uint n1, const uint n2, const uint n3,
                         __global const real *trig, MATERIAL_PARAMS,
                         __global real *f_r, __global real *f_g, __global real *f_b)
{
    int g = get_global_id(0);
    if (g >= n) return;
    real3 wi, wo;
    table_cell_directions(start + (uint)g, param, n0, n1, n2, n3, trig, &wi, &wo);
    real3 f = table_value(material_brdf(wi, wo, MATERIAL_ARGS), wi, wo);
    f_r[g] = f.x;
    f_g[g] = f.y;
    f_b[g] = f.z;
}

/* Rows [row_start, row_start + n_rows) of a Rusinkiewicz table (table_rows.h): work item g
 * writes the n3 cells of row row_start + g at g·n3 of the output planes.  The lobes
 * (table_rows.h row_sum_lobes) are the exact top interface (options & OPT_EXACT_TOP) with
 * its Fresnel RGB at cos θd of sample i2 from top_fresnel + 3 i2 (interface_fresnel_at;
 * not read otherwise), and, when `lobes` is non-zero, the statistical lobes of the node
 * row_lobes + i2 · (MAX_INTERFACES · LOBE_RECORD) (lobe_cache.h records), computed at
 * μ0 = cos θd of sample i2 (half-vector recursion; the host routes other options to
 * bake_table), times their energy cap from the table cap (statistical_cap.h
 * row_statistical_cap; read only with `lobes`).  Both per θd sample, not per row: a
 * conductor's Fresnel costs more than a row of G2s. */
__kernel void bake_table_rows(const uint row_start, const uint n_rows,
                              const uint n0, const uint n1, const uint n2, const uint n3,
                              __global const real *restrict trig,
                              __global const real *restrict layers, const int options,
                              __global const real *restrict top_fresnel,
                              __global const real *restrict row_lobes, const int lobes,
                              __global const real *restrict cap,
                              __global real *restrict f_r, __global real *restrict f_g,
                              __global real *restrict f_b)
{
    uint g = get_global_id(0);
    if (g >= n_rows) return;
    uint row = row_start + g;
    uint i2 = row % n2, rest = row / n2;
    uint i1 = rest % n1, i0 = rest / n1;
    __global const real *t0 = trig, *t1 = t0 + 2 * n0, *t2 = t1 + 2 * n1, *t3 = t2 + 2 * n2;
    real cth = t0[i0], sth = t0[n0 + i0], cph = t1[i1], sph = t1[n1 + i1];
    real ctd = t2[i2], std = t2[n2 + i2];
    __global real *r = f_r + (size_t)g * n3, *gg = f_g + (size_t)g * n3, *b = f_b + (size_t)g * n3;
    row_clear(n3, r, gg, b);
    if (lobes) {
        row_sum_lobes(options, row_lobes + i2 * (MAX_INTERFACES * LOBE_RECORD), cth, sth, cph,
                      sph, ctd, std, t3, t3 + n3, n3, r, gg, b);
        row_statistical_cap(cap, cth, sth, cph, sph, ctd, std, t3, t3 + n3, n3, r, gg, b);
    }
    if (options & OPT_EXACT_TOP)
        row_add_top_lobe(layers, top_fresnel + 3 * i2, cth, sth, cph, sph, ctd, std, t3,
                         t3 + n3, n3, r, gg, b);
    row_finish(cth, sth, ctd, std, t3, n3, r, gg, b);
}

/* Rows [row_start, row_start + n_rows) of a Rusinkiewicz table under the refracted-lobe
 * model (refracted.h refracted_brdf), laid out as bake_table_rows' (row row_start + i at
 * i·n3 of the output planes): the exact top lobe with its Fresnel RGB at cos θd of sample
 * i2 from top_fresnel + 3 i2 (table_rows.h row_add_lobe), the deeper lobes from the tile
 * records of the direction cache (n_nodes nodes) and the weight table (refracted_rows.h;
 * brdfgen/refracted.py refracted_tile_records) and the cap table in ms (refracted_rows.h
 * refracted_rows_add_deeper).  Work item g evaluates a block of up to REFR_ROW_BLOCK rows
 * that share (θh, θd) -- the φh samples i1 of block g / n2 of its θh (blocks of
 * REFR_ROW_BLOCK φh samples, counted from the block holding row_start), θd sample g % n2
 * -- less the rows outside the range; items with none return (brdfgen/tables/kernel.py
 * refracted_row_items: how many work items cover the range). */
__kernel void bake_table_refracted_rows(const uint row_start, const uint n_rows,
                                        const uint n0, const uint n1, const uint n2,
                                        const uint n3, __global const real *restrict trig,
                                        __global const real *restrict layers,
                                        const int n_layers, const int options,
                                        __global const real *restrict top_fresnel,
                                        __global const real *restrict tile,
                                        const int n_nodes,
                                        __global const real *restrict ms,
                                        __global real *restrict f_r,
                                        __global real *restrict f_g,
                                        __global real *restrict f_b)
{
    uint g = get_global_id(0);
    uint per_th = (n1 + REFR_ROW_BLOCK - 1) / REFR_ROW_BLOCK;    /* blocks per θh sample */
    uint q0 = row_start / n2;                                    /* i0 · n1 + i1 of row_start */
    uint block = (q0 / n1) * per_th + (q0 % n1) / REFR_ROW_BLOCK + g / n2;
    uint i2 = g % n2, i0 = block / per_th;
    uint i1a = (block % per_th) * REFR_ROW_BLOCK;
    uint i1b = i1a + REFR_ROW_BLOCK < n1 ? i1a + REFR_ROW_BLOCK : n1;
    uint first = i0 * n1 * n2 + i2, row_end = row_start + n_rows;  /* row of i1 = 0 */
    while (i1a < i1b && first + i1a * n2 < row_start) ++i1a;
    while (i1b > i1a && first + (i1b - 1) * n2 >= row_end) --i1b;
    if (i1a >= i1b) return;
    __global const real *t0 = trig, *t1 = t0 + 2 * n0, *t2 = t1 + 2 * n1, *t3 = t2 + 2 * n2;
    real cth = t0[i0], sth = t0[n0 + i0], ctd = t2[i2], std = t2[n2 + i2];
    __global const real *tf = top_fresnel + 3 * i2;
    size_t out0 = (size_t)(first + i1a * n2 - row_start) * n3;
    uint stride = n2 * n3;
    for (uint i1 = i1a; i1 < i1b; ++i1) {
        size_t o = out0 + (size_t)(i1 - i1a) * stride;
        row_clear(n3, f_r + o, f_g + o, f_b + o);
        row_add_lobe((real3)(tf[0], tf[1], tf[2]), layers[LAYER_ALPHA_X],
                     layers[LAYER_ALPHA_Y], layers[LAYER_COS_PHI], layers[LAYER_SIN_PHI],
                     cth, sth, t1[i1], t1[n1 + i1], ctd, std, t3, t3 + n3, n3, f_r + o,
                     f_g + o, f_b + o);
    }
    refracted_rows_add_deeper(layers, n_layers, tile, n_nodes, ms, options, cth, sth,
                              t1 + i1a, t1 + n1 + i1a, (int)(i1b - i1a), ctd, std, t3,
                              t3 + n3, n3, stride, f_r + out0, f_g + out0, f_b + out0);
    for (uint i1 = i1a; i1 < i1b; ++i1) {
        size_t o = out0 + (size_t)(i1 - i1a) * stride;
        row_finish(cth, sth, ctd, std, t3, n3, f_r + o, f_g + o, f_b + o);
    }
}

/* The direction pairs of cells [start, start + n): what bake_table evaluates, for tests
 * against the NumPy twin and for evaluating the same cells elsewhere. */
__kernel void table_directions(const uint start, const int n, const int param,
                               const uint n0, const uint n1, const uint n2, const uint n3,
                               __global const real *trig,
                               __global real *wi_x, __global real *wi_y, __global real *wi_z,
                               __global real *wo_x, __global real *wo_y, __global real *wo_z)
{
    int g = get_global_id(0);
    if (g >= n) return;
    real3 wi, wo;
    table_cell_directions(start + (uint)g, param, n0, n1, n2, n3, trig, &wi, &wo);
    wi_x[g] = wi.x;
    wi_y[g] = wi.y;
    wi_z[g] = wi.z;
    wo_x[g] = wo.x;
    wo_y[g] = wo.y;
    wo_z[g] = wo.z;
}
