/* calibrated.cl -- entry points of the calibrated model (calibration.h; docs/calibrated.md).
 *
 *  - calibration_walks: item = (stream, sample) of the forward walk of the Monte Carlo
 *    reference (mc_layered.h mc_forward_sample, Philox tag CALIB_MC_TAG): writes the exit's
 *    half-vector bin (calibration_bin; -1 for paths that did not exit or whose deepest
 *    interface is above min_depth), the deepest interface and the weight, for the host to
 *    reduce in fixed order (brdfgen/calibrated/walks.py).  Items depend on their global
 *    index alone, so any chunking gives the same bits.
 *  - eval_calibrated: f(wi, wo) of the calibrated model at direction pairs: the analytic
 *    value of material_brdf (material.h; from the lobe cache for large batches, as
 *    brdfgen.evaluate's analytic path) corrected by calibrated_brdf.
 *  - table_add_calibration: the same correction applied in place to a chunk of table cells
 *    that bake_table or bake_table_rows (bake_table.cl) has just computed: cells
 *    [first, first + n) at buffer positions 0 .. n - 1; cells marked TABLE_INVALID stay so.
 *    layers: the packed stack (its first row, the top interface, is read).
 */
#include "brdfgen_real.h"
#include "calibration.h"
#include "material.h"
#include "mc_layered.h"
#include "table_param.h"

__kernel void calibration_walks(__global const real *wi_x, __global const real *wi_y,
                                __global const real *wi_z, __global const real *stack,
                                const int n_interfaces, const uint key0, const uint key1,
                                const uint samples, const int max_depth,
                                const ulong item_offset, const uint n_items,
                                const int n_theta_h, const int n_phi_h, const int relative,
                                const int min_depth, __global int *bin, __global int *depth,
                                __global real *w_r, __global real *w_g, __global real *w_b)
{
    uint gid = get_global_id(0);
    if (gid >= n_items) return;
    ulong item = item_offset + gid;
    uint stream = (uint)(item / samples);
    uint sample = (uint)(item % samples);
    real3 wi = (real3)(wi_x[stream], wi_y[stream], wi_z[stream]);
    mc_rng g = mc_rng_init(stream, sample, CALIB_MC_TAG, key0, key1);
    real3 we, wt;
    int k = mc_forward_sample(stack, n_interfaces, wi, max_depth, &g, &we, &wt);
    bin[gid] = k >= min_depth ? calibration_bin(wi, we, n_theta_h, n_phi_h, relative) : -1;
    depth[gid] = k;
    w_r[gid] = wt.x;
    w_g[gid] = wt.y;
    w_b[gid] = wt.z;
}

/* The planar pairs and half vectors of eval_pairs.cl load_pairs (h is not read:
 * material_brdf forms its own), f written as n rows of RGB, as eval_material. */
__kernel void eval_calibrated(__global const real *wi_x, __global const real *wi_y,
                              __global const real *wi_z, __global const real *wo_x,
                              __global const real *wo_y, __global const real *wo_z,
                              __global const real *h_x, __global const real *h_y,
                              __global const real *h_z, MATERIAL_PARAMS,
                              __global const real *calib, __global real *f, const int n)
{
    int i = get_global_id(0);
    if (i >= n) return;
    real3 wi = (real3)(wi_x[i], wi_y[i], wi_z[i]);
    real3 wo = (real3)(wo_x[i], wo_y[i], wo_z[i]);
    real3 v = calibrated_brdf(calib, material_brdf(wi, wo, MATERIAL_ARGS),
                              top_interface_brdf(wi, wo, layers), wi, wo);
    f[3 * i] = v.x;
    f[3 * i + 1] = v.y;
    f[3 * i + 2] = v.z;
}

__kernel void table_add_calibration(const uint first, const uint n, const int param,
                                    const uint n0, const uint n1, const uint n2, const uint n3,
                                    __global const real *trig, __global const real *layers,
                                    __global const real *calib,
                                    __global real *f_r, __global real *f_g, __global real *f_b)
{
    uint g = get_global_id(0);
    if (g >= n) return;
    real3 f = (real3)(f_r[g], f_g[g], f_b[g]);
    if (f.x < R(0.0)) return;   /* TABLE_INVALID: a direction at or below the horizon */
    real3 wi, wo;
    table_cell_directions(first + g, param, n0, n1, n2, n3, trig, &wi, &wo);
    f = table_value(calibrated_brdf(calib, f, top_interface_brdf(wi, wo, layers), wi, wo), wi,
                    wo);
    f_r[g] = f.x;
    f_g[g] = f.y;
    f_b[g] = f.z;
}
