/* eval_brdf.cl -- entry points that evaluate a material's BRDF at arrays of direction
 * pairs.  Work item i reads wi[i], wo[i] (structure-of-arrays: PoCL does not vectorise
 * float4 loads, toolchain.md §1) and writes f(wi, wo) as three planar RGB arrays.
 * Inputs: unit directions in the surface frame; layer: the packed stack (layer_layout.h).
 */
#include "brdfgen_real.h"
#include "layer_layout.h"
#include "material.h"

/* A material of one interface (dielectric or conductor) under air. */
__kernel void eval_single_interface(__global const real *wi_x, __global const real *wi_y,
                                    __global const real *wi_z, __global const real *wo_x,
                                    __global const real *wo_y, __global const real *wo_z,
                                    __constant real *layer,
                                    __global real *f_r, __global real *f_g, __global real *f_b,
                                    const int n)
{
    int i = get_global_id(0);
    if (i >= n) return;
    real3 wi = (real3)(wi_x[i], wi_y[i], wi_z[i]);
    real3 wo = (real3)(wo_x[i], wo_y[i], wo_z[i]);
    real3 eta = (real3)(layer[LAYER_ETA], layer[LAYER_ETA + 1], layer[LAYER_ETA + 2]);
    real3 k = (real3)(layer[LAYER_K], layer[LAYER_K + 1], layer[LAYER_K + 2]);
    real3 f = interface_reflection_rgb(wi, wo, layer[LAYER_ALPHA_X], layer[LAYER_ALPHA_Y],
                                       layer[LAYER_COS_PHI], layer[LAYER_SIN_PHI], eta, k);
    f_r[i] = f.x;
    f_g[i] = f.y;
    f_b[i] = f.z;
}

/* Any material stack (material.h): the entry point brdfgen.evaluate uses. */
__kernel void eval_material(__global const real *wi_x, __global const real *wi_y,
                            __global const real *wi_z, __global const real *wo_x,
                            __global const real *wo_y, __global const real *wo_z,
                            MATERIAL_PARAMS,
                            __global real *f_r, __global real *f_g, __global real *f_b,
                            const int n)
{
    int i = get_global_id(0);
    if (i >= n) return;
    real3 wi = (real3)(wi_x[i], wi_y[i], wi_z[i]);
    real3 wo = (real3)(wo_x[i], wo_y[i], wo_z[i]);
    real3 f = material_brdf(wi, wo, MATERIAL_ARGS);
    f_r[i] = f.x;
    f_g[i] = f.y;
    f_b[i] = f.z;
}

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
