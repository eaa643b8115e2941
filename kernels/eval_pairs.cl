/* eval_pairs.cl -- the per-pair entry points of brdfgen.evaluate for arrays of direction
 * pairs: reading the caller's arrays (validation and the half vector fused in) and the
 * single-interface BRDF.
 *
 * Written for PoCL's work-group vectoriser, which runs a kernel's work items as one loop
 * and widens it when the body is straight-line scalar code: no OpenCL builtin calls
 * (vsqrt, vfabs, ... of brdfgen_real.h), no float3, selects instead of branches,
 * structure-of-arrays loads, every helper inlined (docs/performance.md).  The layered
 * entry points are in eval_brdf.cl.  Every kernel's global size is n rounded up to whole
 * work-groups, and so are the planar arrays: the surplus items of load_pairs read pair
 * n − 1 again (a clamped index: its loads are gathers anyway, the rows being AoS), those of
 * the pair kernels compute on the padding and store nothing.  Indices stay the work-item
 * id itself, so the planar loads are contiguous vector loads, not gathers.
 */
#include "brdfgen_real.h"
#include "microfacet_interface.h"
#include "pair_rows.h"

/* load_pairs for rows of float (IN_F32) and, where the device has doubles, of double: the
 * caller's (n, 3) arrays are read as they are (row i at w + i·stride; stride 0 broadcasts
 * one direction) and written as planar `real` arrays wi, wo and h, the unit half vector of
 * the pair on the side of +z, with bad[i] the unit-vector check of the pair (pair_rows.h
 * PAIR_ROW: both in the input's precision; W, the type they are computed in, the wider of
 * the input's and `real`).  brdfgen.evaluate passes lo2, hi2 = (1 ∓ UNIT_TOLERANCE)².  One
 * pass over the input: the validation and the half vector cost no extra read. */
#define LOAD_PAIRS(NAME, IN, W, SQRT)                                                         \
__kernel void NAME(__global const IN *restrict wi, const int stride_i,                     \
                   __global const IN *restrict wo, const int stride_o,                     \
                   const W lo2, const W hi2,                                               \
                   __global real *restrict wi_x, __global real *restrict wi_y,             \
                   __global real *restrict wi_z, __global real *restrict wo_x,             \
                   __global real *restrict wo_y, __global real *restrict wo_z,             \
                   __global real *restrict h_x, __global real *restrict h_y,               \
                   __global real *restrict h_z, __global uchar *restrict bad, const int n) \
{                                                                                          \
    int i = (int)get_global_id(0);                                                         \
    int j = i < n ? i : n - 1;                                                             \
    PAIR_ROW(W, SQRT, wi, stride_i, wo, stride_o, j, lo2, hi2, wi_x[i], wi_y[i], wi_z[i],  \
             wo_x[i], wo_y[i], wo_z[i], h_x[i], h_y[i], h_z[i], bad[i])                    \
}

#if BRDFGEN_DOUBLE
LOAD_PAIRS(load_pairs_f32, float, double, SQRT_F64)
#else
LOAD_PAIRS(load_pairs_f32, float, float, SQRT_F32)
#endif
#if BRDFGEN_DOUBLE || defined(cl_khr_fp64)
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
LOAD_PAIRS(load_pairs_f64, double, double, SQRT_F64)
#endif

/* f(wi, wo) of one interface under air (microfacet_interface.h interface_reflection_rgb_xyz)
 * at n pairs given as planar arrays (wi, wo and their half vector h, as load_pairs writes
 * them); writes f as n rows of RGB (f[3 i .. 3 i + 2]), the layout of the caller's (n, 3)
 * result.  alpha, rotation (cos φ, sin φ), eta, k: the layer's own (layer_layout.h), as
 * scalars.  One kernel per case of interface_fresnel_rgb (FRESNEL_CASE_*): a case tested
 * per pair keeps PoCL from vectorising, and one program holds all three (one build). */
#define EVAL_INTERFACE_PAIRS(NAME, CASE)                                                   \
__kernel void NAME(__global const real *restrict wi_x, __global const real *restrict wi_y, \
                   __global const real *restrict wi_z, __global const real *restrict wo_x, \
                   __global const real *restrict wo_y, __global const real *restrict wo_z, \
                   __global const real *restrict h_x, __global const real *restrict h_y,   \
                   __global const real *restrict h_z,                                      \
                   const real alpha_x, const real alpha_y,                                 \
                   const real cos_phi, const real sin_phi,                                 \
                   const real eta_r, const real eta_g, const real eta_b,                   \
                   const real k_r, const real k_g, const real k_b,                         \
                   __global real *restrict f, const int n)                                 \
{                                                                                          \
    int i = (int)get_global_id(0);                                                         \
    real r, g, b;                                                                          \
    interface_reflection_rgb_xyz(wi_x[i], wi_y[i], wi_z[i], wo_x[i], wo_y[i], wo_z[i],     \
                                 h_x[i], h_y[i], h_z[i], alpha_x, alpha_y, cos_phi,        \
                                 sin_phi, eta_r, eta_g, eta_b, k_r, k_g, k_b, CASE,        \
                                 &r, &g, &b);                                              \
    if (i < n) {                                                                           \
        f[3 * i] = r;                                                                      \
        f[3 * i + 1] = g;                                                                  \
        f[3 * i + 2] = b;                                                                  \
    }                                                                                      \
}

EVAL_INTERFACE_PAIRS(eval_interface_pairs_dielectric, FRESNEL_CASE_DIELECTRIC)
EVAL_INTERFACE_PAIRS(eval_interface_pairs_conductor, FRESNEL_CASE_CONDUCTOR)
EVAL_INTERFACE_PAIRS(eval_interface_pairs_dielectric_rgb, FRESNEL_CASE_DIELECTRIC_RGB)
