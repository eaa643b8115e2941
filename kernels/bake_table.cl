/* bake_table.cl -- entry points of the dense-table baker (brdfgen/tables/bake.py).
 *
 * Work item g handles table cell start + g: it rebuilds the cell's direction pair from
 * the per-axis cos/sin table (table_param.h, no trig per cell), calls the material's one
 * device function material_brdf (material.h) and writes the three channels to planar
 * output arrays -- the planes of the chunk, ready to be written at their file offsets.
 */
#include "brdfgen_real.h"
#include "material.h"
#include "table_param.h"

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
