/* eval_pairs.cl -- the per-pair entry points of brdfgen.evaluate for arrays of direction
 * pairs: reading the caller's arrays (validation fused in) and the single-interface BRDF.
 *
 * Written for PoCL's work-group vectoriser, which runs a kernel's work items as one loop
 * and widens it when the body is straight-line scalar code: no OpenCL builtin calls
 * (vsqrt, vfabs, ... of brdfgen_real.h), selects instead of branches, structure-of-arrays
 * loads, every helper inlined (docs/performance.md).  The layered entry points are in
 * eval_brdf.cl.
 *
 * The build defines BRDFGEN_IN_DOUBLE to 0 or 1: the element type of the caller's arrays
 * (float or double), read in place whatever the precision of `real`.
 */
#include "brdfgen_real.h"
#include "microfacet_interface.h"

#ifndef BRDFGEN_FRESNEL_CASE
#define BRDFGEN_FRESNEL_CASE FRESNEL_CASE_CONDUCTOR
#endif
#ifndef BRDFGEN_IN_DOUBLE
#define BRDFGEN_IN_DOUBLE 0
#endif
#if BRDFGEN_IN_DOUBLE
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
typedef double in_real;
#else
typedef float in_real;
#endif

/* Directions (n, 3) as the caller holds them (row i at w + i·stride; stride 0 broadcasts
 * one direction) → three planar arrays of `real`, and bad[i] = 1 where w_i is not a unit
 * vector: |w|² outside [lo2, hi2] (brdfgen.evaluate passes (1 ∓ UNIT_TOLERANCE)²),
 * computed in the input's own precision; NaN and ±inf fail both comparisons.  One pass
 * over the input: the validation costs no extra read. */
__kernel void load_directions(__global const in_real *restrict w, const int stride,
                              const in_real lo2, const in_real hi2,
                              __global real *restrict x, __global real *restrict y,
                              __global real *restrict z, __global uchar *restrict bad,
                              const int n)
{
    /* the global size is n rounded up to whole work-groups: the surplus items redo pair
     * n − 1 and store its values again (an early return would branch around the body) */
    int i = (int)get_global_id(0);
    i = i < n ? i : n - 1;
    in_real a = w[i * stride], b = w[i * stride + 1], c = w[i * stride + 2];
    in_real n2 = a * a + b * b + c * c;
    x[i] = (real)a;
    y[i] = (real)b;
    z[i] = (real)c;
    bad[i] = (n2 >= lo2) & (n2 <= hi2) ? 0 : 1;
}

/* f(wi, wo) of one interface under air (microfacet_interface.h interface_reflection_rgb_xyz)
 * at n pairs given as planar arrays; writes f as n rows of RGB (f[3 i .. 3 i + 2]), the
 * layout of the caller's (n, 3) result.  alpha, rotation (cos φ, sin φ), eta, k: the
 * layer's own (layer_layout.h), passed as scalars; the build defines BRDFGEN_FRESNEL_CASE,
 * the material's case of interface_fresnel_rgb (microfacet_interface.h). */
__kernel void eval_interface_pairs(__global const real *restrict wi_x,
                                   __global const real *restrict wi_y,
                                   __global const real *restrict wi_z,
                                   __global const real *restrict wo_x,
                                   __global const real *restrict wo_y,
                                   __global const real *restrict wo_z,
                                   const real alpha_x, const real alpha_y,
                                   const real cos_phi, const real sin_phi,
                                   const real eta_r, const real eta_g, const real eta_b,
                                   const real k_r, const real k_g, const real k_b,
                                   __global real *restrict f, const int n)
{
    /* the global size is n rounded up to whole work-groups: the surplus items redo pair
     * n − 1 and store its values again (an early return would branch around the body) */
    int i = (int)get_global_id(0);
    i = i < n ? i : n - 1;
    real r, g, b;
    interface_reflection_rgb_xyz(wi_x[i], wi_y[i], wi_z[i], wo_x[i], wo_y[i], wo_z[i],
                                 alpha_x, alpha_y, cos_phi, sin_phi, eta_r, eta_g, eta_b,
                                 k_r, k_g, k_b, BRDFGEN_FRESNEL_CASE, &r, &g, &b);
    f[3 * i] = r;
    f[3 * i + 1] = g;
    f[3 * i + 2] = b;
}
